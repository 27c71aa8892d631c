#pragma once
// A test's host end of the serial protocol (docs/protocol.md) on a real line: frames out with
// fs_frame_encode, bytes in through fs_decoder_push over what SerialPort::read_some returns.
// The device tests (virtual device, simavr) and the CLI's virtual-device test share it.
#include <chrono>
#include <cstdint>
#include <string>

#include "drivers/protocol/fulcrum_serial.h"
#include "drivers/serial/serial_port.hpp"

namespace fulcrum::test {

class SerialHost {
public:
    using steady = std::chrono::steady_clock;
    using SerialPort = drivers::SerialPort;
    using SerialStatus = drivers::SerialStatus;

    SerialPort port;
    fs_decoder rx{};
    std::uint16_t seq = 0;              // of the last frame sent with send()
    SerialStatus last = SerialStatus::ok;
    steady::time_point arrived{};       // when the bytes of the last frame returned from read_some
    std::size_t bytes_sent = 0;         // every byte written

    SerialHost() { fs_decoder_init(&rx); }
    SerialHost(const SerialHost&) = delete;
    SerialHost& operator=(const SerialHost&) = delete;

    bool open(const std::string& path, std::uint32_t baud = 1000000) { return port.open(path, baud) == SerialStatus::ok; }

    // A frame with the next sequence number / with this one.
    bool send(std::uint8_t type, const std::uint8_t* payload = nullptr, std::size_t n = 0) {
        return send_seq(type, ++seq, payload, n);
    }
    bool send_seq(std::uint8_t type, std::uint16_t frame_seq, const std::uint8_t* payload = nullptr, std::size_t n = 0) {
        std::uint8_t wire[FS_MAX_ENCODED];
        const std::size_t len = fs_frame_encode(type, frame_seq, payload, n, wire);
        return len > 0 && send_raw(wire, len);
    }
    bool send_raw(const std::uint8_t* bytes, std::size_t n) {
        last = port.write_all(bytes, n, 100000);
        if (last == SerialStatus::ok) bytes_sent += n;
        return last == SerialStatus::ok;
    }
    bool command(std::int16_t pwm, std::uint16_t for_seq) {
        std::uint8_t p[FS_COMMAND_SIZE];
        const fs_command c{pwm, for_seq};
        fs_command_write(&c, p);
        return send(FS_COMMAND, p, sizeof p);
    }

    // The next valid frame within timeout_s; false on a timeout or when the line went away
    // (`last` says which).
    bool next(fs_frame& f, double timeout_s) {
        const auto until = steady::now() + std::chrono::duration_cast<steady::duration>(std::chrono::duration<double>(timeout_s));
        for (;;) {
            while (pos_ < n_)
                if (fs_decoder_push(&rx, buf_[pos_++], &f) == FS_FRAME) return true;
            const auto left = std::chrono::duration_cast<std::chrono::microseconds>(until - steady::now()).count();
            if (left <= 0) {
                last = SerialStatus::timeout;
                return false;
            }
            pos_ = n_ = 0;
            last = port.read_some(buf_, sizeof buf_, left, n_);
            arrived = steady::now();
            if (last == SerialStatus::disconnected || last == SerialStatus::error) return false;
        }
    }
    // The next frame of one type, anything before it skipped.
    bool next_of(std::uint8_t type, fs_frame& f, double timeout_s) {
        const auto until = steady::now() + std::chrono::duration_cast<steady::duration>(std::chrono::duration<double>(timeout_s));
        while (next(f, std::chrono::duration<double>(until - steady::now()).count()))
            if (f.type == type) return true;
        return false;
    }
    bool next_sample(fs_sample& s, std::uint16_t& sample_seq, double timeout_s) {
        fs_frame f{};
        if (!next_of(FS_SAMPLE, f, timeout_s)) return false;
        sample_seq = f.seq;
        return fs_sample_read(&f, &s) == 1;
    }
    // CONFIGURE until its ACK (docs/protocol.md: acknowledged, retried by the host).
    bool configure(const fs_configure& c, int attempts = 5) {
        std::uint8_t p[FS_CONFIGURE_SIZE];
        fs_configure_write(&c, p);
        for (int attempt = 0; attempt < attempts; ++attempt) {
            if (!send(FS_CONFIGURE, p, sizeof p)) return false;
            const std::uint16_t sent = seq;
            const auto until = steady::now() + std::chrono::milliseconds(200);
            fs_frame f{};
            while (next(f, std::chrono::duration<double>(until - steady::now()).count())) {
                fs_ack a{};
                if (fs_ack_read(&f, &a) && a.type == FS_CONFIGURE && a.seq == sent) return true;
            }
        }
        return false;
    }
    std::uint32_t bad_frames() const { return rx.crc_errors + rx.cobs_errors + rx.version_errors + rx.overflows; }
    // Bytes of the last read not decoded yet: a newer frame may be among them.
    bool more_buffered() const { return pos_ < n_; }

private:
    std::uint8_t buf_[4096];
    std::size_t n_ = 0, pos_ = 0;
};

}  // namespace fulcrum::test
