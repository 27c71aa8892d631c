#include "drivers/serial/serial_rig.hpp"

#include <termios.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "drivers/arduino/firmware_core.h"

namespace fulcrum::drivers {

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kRadPerCount = 2.0 * kPi / 16384.0;
constexpr std::uint16_t kFirmwareMajor = 1;

std::int64_t us(double s) { return static_cast<std::int64_t>(std::llround(s * 1e6)); }

// A count difference wrapped to [-8192, 8191].
std::int64_t wrap_counts(std::int64_t d) {
    d %= 16384;
    if (d < -8192) d += 16384;
    if (d >= 8192) d -= 16384;
    return d;
}

std::uint16_t count_offset(std::uint16_t zero, double rad) {
    const std::int64_t c = static_cast<std::int64_t>(zero) + std::llround(rad / kRadPerCount);
    return static_cast<std::uint16_t>(((c % 16384) + 16384) % 16384);
}

std::int16_t limit_counts(double rad) {
    if (rad <= 0) return 0;
    return static_cast<std::int16_t>(std::min<long long>(8191, std::llround(rad / kRadPerCount)));
}
}  // namespace

const char* to_string(SerialMode mode) { return mode == SerialMode::host ? "host" : "onboard"; }

SerialRig::SerialRig(const core::Plant& plant, SerialRigConfig config)
    : plant_(plant.clone()), c_(std::move(config)), stats_(std::make_shared<LinkStats>()) {
    const double period_us = c_.period_s * 1e6;
    if (!(std::abs(period_us - std::round(period_us)) < 1e-6) || period_us < FW_MIN_PERIOD_US || period_us > 65535)
        throw std::invalid_argument("the device ticks on whole microseconds from " + std::to_string(FW_MIN_PERIOD_US) +
                                    " to 65535 us");
    if (c_.velocity_window < 1 || c_.velocity_window > static_cast<int>(FW_MAX_WINDOW))
        throw std::invalid_argument("the firmware's velocity window is 1 to 16 samples");
    for (const auto& p : plant_->parameters())
        if (p.name == "v_supply") v_supply_ = p.value;
    pwm_limit_ = std::clamp(static_cast<int>(std::lround(c_.saturation_v * 255.0 / v_supply_)), 0, 255);
    const auto names = plant_->state_names();
    const auto units = plant_->state_units();
    for (auto i : plant_->measured_states())
        measured_.push_back({names[static_cast<std::size_t>(i)], units[static_cast<std::size_t>(i)]});
    commands_.push_back({"u", "V"});
    y_ = Eigen::VectorXd::Zero(2);
    u_applied_ = Eigen::VectorXd::Zero(1);
    volts_ = Eigen::VectorXd::Zero(1);
    fs_decoder_init(&rx_);
}

SerialRig::~SerialRig() {
    if (active_) deactivate();
}

core::RigStatus SerialRig::fail(core::RigStatus s, std::string what) {
    error_ = std::move(what);
    return s;
}

int SerialRig::pwm_of(double volts) const {
    Eigen::VectorXd v(1);
    v << (std::isfinite(volts) ? volts : 0.0);
    // The plant's input path (Listing 3.6's map, its minimum duty), so a run on the rig gets
    // the same duty counts as the same run in simulation.
    const double applied = plant_->actuate(v)(0);
    return std::clamp(static_cast<int>(std::lround(applied * 255.0 / v_supply_)), -pwm_limit_, pwm_limit_);
}

double SerialRig::volts_of(int pwm) const { return v_supply_ * pwm / 255.0; }

SerialStatus SerialRig::send(std::uint8_t type, std::uint16_t seq, const std::uint8_t* payload, std::size_t n) {
    std::uint8_t wire[FS_MAX_ENCODED];
    const std::size_t len = fs_frame_encode(type, seq, payload, n, wire);
    const SerialStatus s = port_.write_all(wire, len, 5000);
    if (s == SerialStatus::ok) stats_->bytes_out.fetch_add(len, std::memory_order_relaxed);
    return s;
}

void SerialRig::on_frame(const fs_frame& f, Clock::time_point at) {
    switch (f.type) {
        case FS_SAMPLE: {
            Received r{};
            if (!fs_sample_read(&f, &r.sample)) return;
            r.seq = f.seq;
            r.at = at;
            if (ring_size_ == kRing) {  // the loop fell 64 samples behind: the oldest is lost
                ring_head_ = (ring_head_ + 1) % kRing;
                --ring_size_;
            }
            ring_[(ring_head_ + ring_size_) % kRing] = r;
            ++ring_size_;
            newest_seq_ = r.seq;
            break;
        }
        case FS_CAPS:
            got_caps_ = fs_caps_read(&f, &caps_) != 0;
            break;
        case FS_ACK:
            got_ack_ = fs_ack_read(&f, &ack_) != 0;
            // The device streams samples while idle too (flags without RUNNING); the run's
            // samples are those after the ACK of its CONFIGURE.
            if (got_ack_ && ack_.type == FS_CONFIGURE) ring_size_ = 0;
            break;
        case FS_ERROR:
            got_error_ = fs_error_read(&f, &device_error_) != 0;
            break;
        default:
            break;  // a frame type meant for the device: ignored
    }
}

SerialStatus SerialRig::pump(std::int64_t timeout_us) {
    std::uint8_t buf[256];
    std::size_t got = 0;
    const SerialStatus s = port_.read_some(buf, sizeof buf, timeout_us, got);
    if (s != SerialStatus::ok) {
        if (s != SerialStatus::timeout)
            error_ = s == SerialStatus::disconnected
                         ? "the serial line " + c_.port + " went away (unplugged?)"
                         : "the serial line " + c_.port + " failed: " + port_.error();
        return s;
    }
    const auto at = Clock::now();
    stats_->bytes_in.fetch_add(got, std::memory_order_relaxed);
    fs_frame f{};
    for (std::size_t i = 0; i < got; ++i)
        if (fs_decoder_push(&rx_, buf[i], &f) == FS_FRAME) on_frame(f, at);
    stats_->frames_ok.store(rx_.frames_ok, std::memory_order_relaxed);
    stats_->crc_errors.store(rx_.crc_errors, std::memory_order_relaxed);
    stats_->cobs_errors.store(rx_.cobs_errors + rx_.overflows, std::memory_order_relaxed);
    stats_->version_errors.store(rx_.version_errors, std::memory_order_relaxed);
    return SerialStatus::ok;
}

core::RigStatus SerialRig::request(std::uint8_t type, const std::uint8_t* payload, std::size_t n, std::uint8_t answer,
                                   const char* what) {
    for (int attempt = 0; attempt < std::max(1, c_.retries); ++attempt) {
        const std::uint16_t seq = ++tx_seq_;
        got_caps_ = got_ack_ = got_error_ = false;
        const SerialStatus s = send(type, seq, payload, n);
        if (s == SerialStatus::disconnected || s == SerialStatus::error)
            return fail(core::RigStatus::error, std::string("sending ") + what + " to " + c_.port + ": " + port_.error());
        const auto deadline = Clock::now() + std::chrono::microseconds(us(c_.reply_timeout_s));
        while (Clock::now() < deadline) {
            const auto left = std::chrono::duration_cast<std::chrono::microseconds>(deadline - Clock::now()).count();
            const SerialStatus r = pump(std::max<std::int64_t>(left, 1));
            if (r == SerialStatus::disconnected || r == SerialStatus::error) return core::RigStatus::error;
            if (answer == FS_CAPS && got_caps_) return core::RigStatus::ok;
            if (answer == FS_ACK && got_ack_ && ack_.type == type && ack_.seq == seq) return core::RigStatus::ok;
            if (got_error_) {
                if (device_error_.code == FS_ERR_BAD_CONFIG)
                    return fail(core::RigStatus::error, std::string("the device refused the configuration (field ") +
                                                            std::to_string(device_error_.detail) +
                                                            " of docs/protocol.md's CONFIGURE)");
                return fail(core::RigStatus::error, std::string("the device answered ") + what + " with error code " +
                                                        std::to_string(device_error_.code));
            }
        }
    }
    return fail(core::RigStatus::timeout, std::string("no answer to ") + what + " from " + c_.port + " after " +
                                              std::to_string(std::max(1, c_.retries)) + " tries of " +
                                              std::to_string(us(c_.reply_timeout_s) / 1000) +
                                              " ms (is it the Fulcrum firmware, at " + std::to_string(c_.baud) +
                                              " baud?)");
}

core::RigStatus SerialRig::configure() {
    error_.clear();
    port_.close();
    if (port_.open(c_.port, c_.baud) != SerialStatus::ok)
        return fail(core::RigStatus::error, "could not open the rig's port: " + port_.error());
    tcflush(port_.fd(), TCIOFLUSH);  // what an earlier session left in the line is not ours
    fs_decoder_init(&rx_);
    const core::RigStatus s = request(FS_HELLO, nullptr, 0, FS_CAPS, "HELLO");
    if (s != core::RigStatus::ok) return s;
    stats_->firmware_version.store(caps_.firmware_version, std::memory_order_relaxed);
    const unsigned period_us = static_cast<unsigned>(std::lround(c_.period_s * 1e6));
    if ((caps_.firmware_version >> 8) != kFirmwareMajor)
        return fail(core::RigStatus::error, "the device on " + c_.port + " runs firmware " +
                                                std::to_string(caps_.firmware_version >> 8) + "." +
                                                std::to_string(caps_.firmware_version & 0xFF) + "; this console speaks " +
                                                std::to_string(kFirmwareMajor) + ".x: flash drivers/arduino/");
    if (caps_.encoder_bits != 14 || caps_.pwm_max != 255)
        return fail(core::RigStatus::error, "the device on " + c_.port + " has " + std::to_string(caps_.encoder_bits) +
                                                "-bit encoders and PWM max " + std::to_string(caps_.pwm_max) +
                                                "; the furuta rig has 14 and 255");
    if (period_us < caps_.min_period_us)
        return fail(core::RigStatus::error, "dt_s = " + std::to_string(c_.period_s) + " s is faster than the device's " +
                                                std::to_string(caps_.min_period_us) + " us");
    return core::RigStatus::ok;
}

core::RigStatus SerialRig::activate() {
    fs_configure cfg{};
    cfg.period_us = static_cast<std::uint16_t>(std::lround(c_.period_s * 1e6));
    cfg.mode = c_.mode == SerialMode::host ? FS_MODE_HOST : FS_MODE_ONBOARD;
    cfg.velocity_window = static_cast<std::uint8_t>(c_.velocity_window);
    cfg.pwm_limit = static_cast<std::uint16_t>(pwm_limit_);
    cfg.arm_limit = limit_counts(c_.device_arm_limit_rad);
    cfg.pendulum_limit = limit_counts(c_.device_pendulum_limit_rad);
    // The firmware works around the operating point's counts: zero + x_op in counts.
    cfg.arm_zero = count_offset(c_.arm_zero, c_.mode == SerialMode::onboard ? c_.x_op(0) : 0.0);
    cfg.pendulum_zero = count_offset(c_.pendulum_zero, c_.mode == SerialMode::onboard ? c_.x_op(1) : 0.0);
    // K in PWM counts per rad and per rad/s (the firmware's u is in counts).
    for (int i = 0; i < 4; ++i) cfg.K[i] = c_.mode == SerialMode::onboard ? static_cast<float>(c_.K(i) * 255.0 / v_supply_) : 0.0f;
    std::uint8_t p[FS_CONFIGURE_SIZE];
    fs_configure_write(&cfg, p);
    ring_size_ = 0;
    const core::RigStatus s = request(FS_CONFIGURE, p, sizeof p, FS_ACK, "CONFIGURE");
    if (s != core::RigStatus::ok) return s;
    active_ = true;
    started_ = false;
    used_ = 0;
    bad_at_.fill(0);
    stats_->stop_confirmed.store(false, std::memory_order_relaxed);
    u_applied_.setZero();
    return core::RigStatus::ok;
}

core::RigStatus SerialRig::use(const Received& r) {
    const fs_sample& s = r.sample;
    stats_->flags.store(s.flags, std::memory_order_relaxed);
    if (s.flags & FS_FLAG_LATE_CMD) stats_->late_commands.fetch_add(1, std::memory_order_relaxed);
    if (s.flags & FS_FLAG_PARITY) stats_->parity_errors.fetch_add(1, std::memory_order_relaxed);
    // A stalled device: its own clock jumped by more than stall_periods between two samples
    // (consecutive ones, or as many periods as samples were lost between them). The
    // microcontroller's timer never skips ticks; a firmware that hung did.
    if (used_ > 0) {
        const auto periods = static_cast<std::uint16_t>(r.seq - last_real_seq_);
        const std::uint32_t gap_us = s.t_us - last_t_us_;
        const double expected_us = static_cast<double>(periods) * c_.period_s * 1e6;
        if (static_cast<double>(gap_us) > expected_us + c_.stall_periods * c_.period_s * 1e6)
            return fail(core::RigStatus::error,
                        "the device stalled: its clock jumped " + std::to_string(gap_us / 1000.0).substr(0, 6) +
                            " ms between two samples " + std::to_string(periods) + " period(s) apart (more than " +
                            std::to_string(c_.stall_periods) + " periods without a tick)");
    }
    last_real_seq_ = r.seq;
    last_t_us_ = s.t_us;
    last_seq_ = r.seq;
    last_at_ = r.at;
    age_s_ = std::chrono::duration<double>(Clock::now() - r.at).count();
    // The arm across turns: the change since the last sample, wrapped (it turns < 180 deg in a
    // period), summed; the pendulum wrapped to (-pi, pi] as the plant has it.
    const std::int64_t arm = wrap_counts(static_cast<std::int64_t>(s.arm) - c_.arm_zero);
    if (used_ == 0) arm_turn_counts_ = arm;
    else arm_turn_counts_ += wrap_counts(arm - last_arm_count_);
    last_arm_count_ = arm;
    y_(0) = static_cast<double>(arm_turn_counts_) * kRadPerCount;
    y_(1) = static_cast<double>(wrap_counts(static_cast<std::int64_t>(s.pendulum) - c_.pendulum_zero)) * kRadPerCount;
    u_applied_(0) = volts_of(s.pwm);
    // The burst check over the last 100 samples.
    const std::uint64_t bad = rx_.crc_errors + rx_.cobs_errors + rx_.version_errors + rx_.overflows;
    const std::uint64_t before = bad_at_[used_ % bad_at_.size()];
    bad_at_[used_ % bad_at_.size()] = bad;
    ++used_;
    const std::uint64_t bad_in_window = bad - (used_ > bad_at_.size() ? before : 0);
    if (used_ > 1 && bad_in_window > static_cast<std::uint64_t>(c_.crc_burst))
        return fail(core::RigStatus::error, std::to_string(bad_in_window) + " bad frames in the last 100 samples (more than " +
                                                std::to_string(c_.crc_burst) + "): the line is unreliable (cable, baud?)");
    if (s.flags & FS_FLAG_WATCHDOG)
        return fail(core::RigStatus::error, "the device's watchdog tripped (no command or heartbeat for 3 periods) and "
                                            "holds PWM 0");
    if (s.flags & FS_FLAG_LIMIT)
        return fail(core::RigStatus::error, "the device's own angle limit tripped and holds PWM 0");
    if (!(s.flags & FS_FLAG_RUNNING))
        return fail(core::RigStatus::error, "the device stopped running (reset or reconfigured by someone else?)");
    stats_->samples.fetch_add(1, std::memory_order_relaxed);  // handed to the loop
    return core::RigStatus::ok;
}

core::RigStatus SerialRig::read(double t, double period) {
    if (!active_) return fail(core::RigStatus::not_active, "read before activate()");
    const std::int64_t k = std::llround(t / (period > 0 ? period : c_.period_s));
    const auto deadline =
        Clock::now() + std::chrono::microseconds(us(started_ ? c_.link_timeout_s : std::max(c_.link_timeout_s, 0.5)));
    for (;;) {
        while (ring_size_ > 0) {
            const Received& r = ring_[ring_head_];
            if (!started_) {
                started_ = true;
                seq0_ = static_cast<std::uint16_t>(r.seq - k);
            }
            const std::uint16_t expected = static_cast<std::uint16_t>(seq0_ + k);
            const auto ahead = static_cast<std::int16_t>(r.seq - expected);
            if (ahead < 0) {  // older than this loop sample (cannot be used any more)
                ring_head_ = (ring_head_ + 1) % kRing;
                --ring_size_;
                continue;
            }
            if (ahead > 0) {  // sample k was lost on the line: hold the last one
                stats_->lost_samples.fetch_add(1, std::memory_order_relaxed);
                last_seq_ = expected;
                age_s_ = 0.0;
                return core::RigStatus::ok;
            }
            const Received got = r;
            ring_head_ = (ring_head_ + 1) % kRing;
            --ring_size_;
            return use(got);
        }
        const auto left = std::chrono::duration_cast<std::chrono::microseconds>(deadline - Clock::now()).count();
        if (left <= 0)
            return fail(core::RigStatus::timeout, "no sample from the device on " + c_.port + " for " +
                                                      std::to_string(us(c_.link_timeout_s) / 1000) +
                                                      " ms: the link is lost (stalled or disconnected device)");
        const SerialStatus s = pump(left);
        if (s == SerialStatus::disconnected || s == SerialStatus::error) return core::RigStatus::error;
    }
}

core::RigStatus SerialRig::write(double /*t*/, double /*period*/, const Eigen::VectorXd& u) {
    if (!active_) return fail(core::RigStatus::not_active, "write before activate()");
    SerialStatus s;
    if (c_.mode == SerialMode::host) {
        std::uint8_t p[FS_COMMAND_SIZE];
        // The firmware takes the command that answers its newest sample. When the line handed
        // over several samples at once (the loop is working through them), a command for
        // the older one would be thrown away as late; it answers the newest instead, so the
        // rig gets the freshest command there is rather than none.
        const std::uint16_t for_seq =
            static_cast<std::int16_t>(newest_seq_ - last_seq_) > 0 && ring_size_ > 0 ? newest_seq_ : last_seq_;
        const fs_command cmd{static_cast<std::int16_t>(pwm_of(u.size() > 0 ? u(0) : 0.0)), for_seq};
        fs_command_write(&cmd, p);
        s = send(FS_COMMAND, ++command_seq_, p, sizeof p);
    } else {
        s = send(FS_HEARTBEAT, ++command_seq_, nullptr, 0);
    }
    if (s != SerialStatus::ok)
        return fail(s == SerialStatus::timeout ? core::RigStatus::timeout : core::RigStatus::error,
                    s == SerialStatus::disconnected ? "the serial line " + c_.port + " went away (unplugged?)"
                                                    : "writing to " + c_.port + ": " + port_.error());
    stats_->commands.fetch_add(1, std::memory_order_relaxed);
    const auto turn = std::chrono::duration_cast<std::chrono::microseconds>(Clock::now() - last_at_).count();
    const auto turn32 = static_cast<std::uint32_t>(std::clamp<std::int64_t>(turn, 0, 1000000000));
    stats_->turnaround_last_us.store(turn32, std::memory_order_relaxed);
    if (turn32 > stats_->turnaround_max_us.load(std::memory_order_relaxed))
        stats_->turnaround_max_us.store(turn32, std::memory_order_relaxed);
    return core::RigStatus::ok;
}

core::RigStatus SerialRig::deactivate() {
    if (!active_) {
        port_.close();
        return core::RigStatus::ok;
    }
    active_ = false;
    // STOP until its ACK: the device says it holds PWM 0 and is idle.
    const std::string before = error_;
    const core::RigStatus s = request(FS_STOP, nullptr, 0, FS_ACK, "STOP");
    stats_->stop_confirmed.store(s == core::RigStatus::ok, std::memory_order_relaxed);
    port_.close();
    if (s != core::RigStatus::ok) {
        error_ = "the device did not confirm the stop: " + error_ + (before.empty() ? "" : " (after: " + before + ")");
        return s;
    }
    error_ = before;
    return core::RigStatus::ok;
}

}  // namespace fulcrum::drivers
