#include "drivers/serial/serial_port.hpp"

#include <fcntl.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>

namespace fulcrum::drivers {
namespace {

speed_t speed_of(unsigned baud, bool& known) {
    known = true;
    switch (baud) {
        case 9600: return B9600;
        case 19200: return B19200;
        case 38400: return B38400;
        case 57600: return B57600;
        case 115200: return B115200;
        case 230400: return B230400;
        case 460800: return B460800;
        case 500000: return B500000;
        case 921600: return B921600;
        case 1000000: return B1000000;
        case 2000000: return B2000000;
        case 4000000: return B4000000;
        default: known = false; return B0;
    }
}

// Raw 8N1: no parity, one stop bit, no flow control, no echo, no signals, no translation;
// reads return what is there (VMIN 0, VTIME 0), poll() does the waiting.
bool make_raw(int fd, speed_t speed, std::string& why) {
    termios t{};
    if (tcgetattr(fd, &t) != 0) {
        why = std::string("tcgetattr: ") + std::strerror(errno);
        return false;
    }
    cfmakeraw(&t);
    t.c_cflag |= CLOCAL | CREAD;
    t.c_cflag &= ~static_cast<tcflag_t>(CSTOPB | PARENB | CRTSCTS);
    t.c_cc[VMIN] = 0;
    t.c_cc[VTIME] = 0;
    if (speed != B0 && (cfsetispeed(&t, speed) != 0 || cfsetospeed(&t, speed) != 0)) {
        why = std::string("cfsetspeed: ") + std::strerror(errno);
        return false;
    }
    if (tcsetattr(fd, TCSANOW, &t) != 0) {
        why = std::string("tcsetattr: ") + std::strerror(errno);
        return false;
    }
    return true;
}

using steady = std::chrono::steady_clock;

// poll() for `events` until the deadline; ok, timeout, disconnected (POLLHUP/POLLERR without
// POLLIN), error.
SerialStatus wait_for(int fd, short events, steady::time_point deadline, std::string& why) {
    for (;;) {
        const auto left = std::chrono::duration_cast<std::chrono::microseconds>(deadline - steady::now()).count();
        pollfd p{fd, events, 0};
        const int ms = left <= 0 ? 0 : static_cast<int>((left + 999) / 1000);
        const int r = poll(&p, 1, ms);
        if (r < 0) {
            if (errno == EINTR) continue;
            why = std::string("poll: ") + std::strerror(errno);
            return SerialStatus::error;
        }
        if (r == 0) return SerialStatus::timeout;
        if (p.revents & events) return SerialStatus::ok;
        if (p.revents & (POLLHUP | POLLERR | POLLNVAL)) {
            why = "the device hung up";
            return SerialStatus::disconnected;
        }
    }
}

SerialStatus read_fd(int fd, std::uint8_t* buf, std::size_t n, std::int64_t timeout_us, std::size_t& got,
                     std::string& why) {
    got = 0;
    if (fd < 0) {
        why = "not open";
        return SerialStatus::error;
    }
    const SerialStatus w = wait_for(fd, POLLIN, steady::now() + std::chrono::microseconds(timeout_us), why);
    if (w != SerialStatus::ok) return w;
    const ssize_t r = ::read(fd, buf, n);
    if (r > 0) {
        got = static_cast<std::size_t>(r);
        return SerialStatus::ok;
    }
    if (r == 0 || errno == EIO) {  // a pty whose other end closed reads EIO; a tty gone, 0
        why = "the device is gone (read returned " + std::string(r == 0 ? "end of file" : "EIO") + ")";
        return SerialStatus::disconnected;
    }
    if (errno == EAGAIN || errno == EINTR) return SerialStatus::timeout;
    why = std::string("read: ") + std::strerror(errno);
    return SerialStatus::error;
}

SerialStatus write_fd(int fd, const std::uint8_t* buf, std::size_t n, std::int64_t timeout_us, std::string& why) {
    if (fd < 0) {
        why = "not open";
        return SerialStatus::error;
    }
    const auto deadline = steady::now() + std::chrono::microseconds(timeout_us);
    std::size_t done = 0;
    while (done < n) {
        const ssize_t r = ::write(fd, buf + done, n - done);
        if (r > 0) {
            done += static_cast<std::size_t>(r);
            continue;
        }
        if (r < 0 && (errno == EAGAIN || errno == EINTR)) {
            const SerialStatus w = wait_for(fd, POLLOUT, deadline, why);
            if (w == SerialStatus::timeout) why = "could not write " + std::to_string(n - done) + " bytes in time";
            if (w != SerialStatus::ok) return w;
            continue;
        }
        if (r < 0 && (errno == EIO || errno == ENXIO || errno == ENODEV)) {
            why = std::string("the device is gone (write: ") + std::strerror(errno) + ")";
            return SerialStatus::disconnected;
        }
        why = std::string("write: ") + std::strerror(errno);
        return SerialStatus::error;
    }
    return SerialStatus::ok;
}

}  // namespace

const char* to_string(SerialStatus s) {
    switch (s) {
        case SerialStatus::ok: return "ok";
        case SerialStatus::timeout: return "timeout";
        case SerialStatus::disconnected: return "disconnected";
        case SerialStatus::error: return "error";
    }
    return "unknown";
}

SerialPort::~SerialPort() { close(); }

SerialStatus SerialPort::fail(SerialStatus s, const std::string& what) {
    error_ = what;
    return s;
}

SerialStatus SerialPort::open(const std::string& path, unsigned baud) {
    close();
    bool known = false;
    const speed_t speed = speed_of(baud, known);
    if (!known)
        return fail(SerialStatus::error, "baud " + std::to_string(baud) +
                                             " is not a rate termios knows (9600 .. 4000000; docs/protocol.md: 1000000)");
    const int fd = ::open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0)
        return fail(errno == ENOENT || errno == ENXIO ? SerialStatus::disconnected : SerialStatus::error,
                    "open " + path + ": " + std::strerror(errno));
    std::string why;
    if (!make_raw(fd, speed, why)) {
        ::close(fd);
        return fail(SerialStatus::error, path + ": " + why);
    }
    tcflush(fd, TCIOFLUSH);  // nothing from before this open
    fd_ = fd;
    path_ = path;
    error_.clear();
    return SerialStatus::ok;
}

void SerialPort::close() {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
}

SerialStatus SerialPort::read_some(std::uint8_t* buf, std::size_t n, std::int64_t timeout_us, std::size_t& got) {
    std::string why;
    const SerialStatus s = read_fd(fd_, buf, n, timeout_us, got, why);
    if (s != SerialStatus::ok && s != SerialStatus::timeout) error_ = path_ + ": " + why;
    return s;
}

SerialStatus SerialPort::write_all(const std::uint8_t* buf, std::size_t n, std::int64_t timeout_us) {
    std::string why;
    const SerialStatus s = write_fd(fd_, buf, n, timeout_us, why);
    if (s != SerialStatus::ok) error_ = path_ + ": " + why;
    return s;
}

PseudoTerminal::~PseudoTerminal() { close(); }

bool PseudoTerminal::open() {
    close();
    const int m = posix_openpt(O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    if (m < 0 || grantpt(m) != 0 || unlockpt(m) != 0) {
        error_ = std::string("cannot make a pseudo-terminal: ") + std::strerror(errno);
        if (m >= 0) ::close(m);
        return false;
    }
    char name[128];
    if (ptsname_r(m, name, sizeof name) != 0) {
        error_ = std::string("ptsname: ") + std::strerror(errno);
        ::close(m);
        return false;
    }
    // The slave in raw mode from the start (the host makes it raw again on open), kept open so
    // that the master does not read EIO before the host comes.
    const int s = ::open(name, O_RDWR | O_NOCTTY | O_CLOEXEC);
    std::string why;
    if (s < 0 || !make_raw(s, B0, why)) {
        error_ = std::string("cannot set up ") + name + ": " + (s < 0 ? std::strerror(errno) : why);
        if (s >= 0) ::close(s);
        ::close(m);
        return false;
    }
    master_ = m;
    slave_keep_ = s;
    slave_path_ = name;
    return true;
}

void PseudoTerminal::close() {
    if (slave_keep_ >= 0) ::close(slave_keep_);
    if (master_ >= 0) ::close(master_);
    slave_keep_ = master_ = -1;
}

SerialStatus PseudoTerminal::read_some(std::uint8_t* buf, std::size_t n, std::int64_t timeout_us, std::size_t& got) {
    std::string why;
    const SerialStatus s = read_fd(master_, buf, n, timeout_us, got, why);
    if (s != SerialStatus::ok && s != SerialStatus::timeout) error_ = why;
    return s;
}

SerialStatus PseudoTerminal::write_all(const std::uint8_t* buf, std::size_t n, std::int64_t timeout_us) {
    std::string why;
    const SerialStatus s = write_fd(master_, buf, n, timeout_us, why);
    if (s != SerialStatus::ok) error_ = why;
    return s;
}

}  // namespace fulcrum::drivers
