#pragma once
// A serial line in raw mode (termios: 8N1, no flow control, no echo, no line discipline), as a
// USB serial adapter (/dev/ttyACM0) or a pseudo-terminal presents it, and the other end of a
// pseudo-terminal for the emulated devices (fulcrum virtual-device, the simavr harness).
//
// Status codes, never exceptions, on the paths a control loop takes (read_some, write_all):
// a rig driver turns them into RigStatus. open() returns a status too, with a message.
//
//   SerialPort port;
//   if (port.open("/dev/ttyACM0", 1000000) != SerialStatus::ok) ... port.error() ...
//   std::uint8_t buf[64];
//   std::size_t got = 0;
//   port.read_some(buf, sizeof buf, 2000 /* us */, got);   // ok, timeout, disconnected, error
#include <cstddef>
#include <cstdint>
#include <string>

namespace fulcrum::drivers {

enum class SerialStatus {
    ok,
    timeout,       // nothing came (read) / could not be written (write) within the time
    disconnected,  // the device is gone: unplugged, or the pty's other end closed
    error          // anything else; error() says what
};
const char* to_string(SerialStatus s);

class SerialPort {
public:
    SerialPort() = default;
    ~SerialPort();  // closes
    SerialPort(const SerialPort&) = delete;
    SerialPort& operator=(const SerialPort&) = delete;

    // Opens `path` in raw 8N1 at `baud` (a rate termios knows: 9600 .. 4000000; on a
    // pseudo-terminal the rate is recorded and ignored). Not the controlling terminal,
    // non-blocking underneath (the timeouts are poll's).
    SerialStatus open(const std::string& path, unsigned baud);
    void close();
    bool is_open() const { return fd_ >= 0; }
    const std::string& path() const { return path_; }
    // The reason of the last status other than ok, e.g. "open /dev/ttyACM0: Permission denied".
    const std::string& error() const { return error_; }

    // Waits up to timeout_us for bytes, then reads what is there (at most n): got > 0 with ok.
    SerialStatus read_some(std::uint8_t* buf, std::size_t n, std::int64_t timeout_us, std::size_t& got);
    // Writes all n bytes within timeout_us.
    SerialStatus write_all(const std::uint8_t* buf, std::size_t n, std::int64_t timeout_us);

    int fd() const { return fd_; }

private:
    SerialStatus fail(SerialStatus s, const std::string& what);

    int fd_ = -1;
    std::string path_, error_;
};

// The device side of a pseudo-terminal: the master, whose slave path (/dev/pts/N) a host opens
// with SerialPort as it would /dev/ttyACM0. Closing it is unplugging the device.
class PseudoTerminal {
public:
    PseudoTerminal() = default;
    ~PseudoTerminal();
    PseudoTerminal(const PseudoTerminal&) = delete;
    PseudoTerminal& operator=(const PseudoTerminal&) = delete;

    // Creates the pair, the slave in raw mode; false with error() on failure.
    bool open();
    void close();  // the host's next read sees `disconnected`
    const std::string& slave_path() const { return slave_path_; }
    const std::string& error() const { return error_; }
    int fd() const { return master_; }

    SerialStatus read_some(std::uint8_t* buf, std::size_t n, std::int64_t timeout_us, std::size_t& got);
    SerialStatus write_all(const std::uint8_t* buf, std::size_t n, std::int64_t timeout_us);

private:
    int master_ = -1;
    int slave_keep_ = -1;  // held open until the host has opened it, so no EIO in between
    std::string slave_path_, error_;
};

}  // namespace fulcrum::drivers
