// drivers/arduino/firmware_core.h with its hardware hooks in memory: what the firmware sends,
// the PWM it applies, period by period, against what seed 001's loop and docs/protocol.md say.
#include "drivers/arduino/firmware_core.h"

#include <catch2/catch.hpp>
#include <cmath>
#include <vector>

namespace {

// An AS5047 word: even parity in bit 15 over the 15 bits below.
std::uint16_t as5047(std::uint16_t count) {
    int ones = 0;
    for (int i = 0; i < 15; ++i) ones += (count >> i) & 1;
    return static_cast<std::uint16_t>(count | ((ones & 1) << 15));
}

struct Board {
    std::uint32_t t_us = 0;
    std::uint16_t arm_word = as5047(0), pendulum_word = as5047(8192);
    std::int16_t pwm = 12345;  // set by fw_init
    std::vector<fs_frame> sent;
    fs_decoder rx{};
    fw_state fw{};

    Board() {
        fs_decoder_init(&rx);
        const fw_hooks hooks = {
            [](void* c) { return static_cast<Board*>(c)->t_us; },
            [](void* c, std::uint16_t* a, std::uint16_t* p) {
                *a = static_cast<Board*>(c)->arm_word;
                *p = static_cast<Board*>(c)->pendulum_word;
            },
            [](void* c, std::int16_t pwm) { static_cast<Board*>(c)->pwm = pwm; },
            [](void* c, const std::uint8_t* b, std::size_t n) {
                auto* self = static_cast<Board*>(c);
                fs_frame f{};
                for (std::size_t i = 0; i < n; ++i)
                    if (fs_decoder_push(&self->rx, b[i], &f) == FS_FRAME) self->sent.push_back(f);
            },
            this};
        fw_init(&fw, &hooks);
    }
    void to_device(std::uint8_t type, std::uint16_t seq, const std::uint8_t* payload, std::size_t n) {
        std::uint8_t wire[FS_MAX_ENCODED];
        const std::size_t len = fs_frame_encode(type, seq, payload, n, wire);
        for (std::size_t i = 0; i < len; ++i) fw_receive(&fw, wire[i]);
    }
    void configure(const fs_configure& c, std::uint16_t seq = 1) {
        std::uint8_t p[FS_CONFIGURE_SIZE];
        fs_configure_write(&c, p);
        to_device(FS_CONFIGURE, seq, p, sizeof p);
    }
    void command(std::int16_t pwm, std::uint16_t for_seq) {
        std::uint8_t p[FS_COMMAND_SIZE];
        const fs_command c{pwm, for_seq};
        fs_command_write(&c, p);
        to_device(FS_COMMAND, 100, p, sizeof p);
    }
    fs_sample tick() {
        t_us += 1000;
        fw_tick(&fw);
        REQUIRE(!sent.empty());
        fs_sample s{};
        REQUIRE(fs_sample_read(&sent.back(), &s));
        return s;
    }
    const fs_frame& last() const { return sent.back(); }
};

fs_configure host_config() {
    fs_configure c{};
    c.period_us = 1000;
    c.mode = FS_MODE_HOST;
    c.velocity_window = 1;
    c.pwm_limit = 200;
    c.arm_zero = 0;
    c.pendulum_zero = 8192;
    return c;
}

}  // namespace

TEST_CASE("firmware: HELLO is answered with its capabilities, a bad CONFIGURE names the field", "[drivers][firmware]") {
    Board b;
    CHECK(b.pwm == 0);  // fw_init drives the output to 0
    b.to_device(FS_HELLO, 1, nullptr, 0);
    fs_caps caps{};
    REQUIRE(fs_caps_read(&b.last(), &caps));
    CHECK(caps.encoder_bits == 14);
    CHECK(caps.pwm_max == 255);
    CHECK(caps.firmware_version == FW_VERSION);
    fs_configure c = host_config();
    c.period_us = 100;  // faster than the firmware holds
    b.configure(c, 5);
    fs_error e{};
    REQUIRE(fs_error_read(&b.last(), &e));
    CHECK(e.code == FS_ERR_BAD_CONFIG);
    CHECK(e.detail == 1);
    // Onboard u = -K x needs 1000 us on the ATmega2560 (measured in simavr); host mode 500.
    c = host_config();
    c.mode = FS_MODE_ONBOARD;
    c.period_us = 500;
    b.configure(c, 8);
    REQUIRE(fs_error_read(&b.last(), &e));
    CHECK(e.detail == 1);
    c.mode = FS_MODE_HOST;
    b.configure(c, 9);
    fs_ack host_fast{};
    REQUIRE(fs_ack_read(&b.last(), &host_fast));
    CHECK(host_fast.seq == 9);
    c = host_config();
    c.pwm_limit = 300;  // beyond 8-bit PWM
    b.configure(c, 6);
    REQUIRE(fs_error_read(&b.last(), &e));
    CHECK(e.detail == 4);
    c = host_config();
    b.configure(c, 7);
    fs_ack a{};
    REQUIRE(fs_ack_read(&b.last(), &a));
    CHECK(a.type == FS_CONFIGURE);
    CHECK(a.seq == 7);
}

TEST_CASE("firmware host mode: a command is applied at the next tick, late ones are held, silence trips the watchdog",
          "[drivers][firmware]") {
    Board b;
    b.configure(host_config());
    fs_sample s = b.tick();  // sample 1, nothing commanded yet
    CHECK(s.pwm == 0);
    CHECK((s.flags & FS_FLAG_RUNNING));
    const std::uint16_t seq1 = b.last().seq;
    b.command(150, seq1);
    s = b.tick();  // one sample of delay: 150 now
    CHECK(s.pwm == 150);
    CHECK(b.pwm == 150);
    CHECK_FALSE((s.flags & FS_FLAG_LATE_CMD));
    b.command(-500, b.last().seq);  // past the limit: clipped
    CHECK(b.tick().pwm == -200);
    b.command(80, static_cast<std::uint16_t>(b.last().seq - 1));  // answers an older sample: too late
    s = b.tick();
    CHECK(s.pwm == -200);  // the last one held
    CHECK((s.flags & FS_FLAG_LATE_CMD));
    CHECK(b.fw.late_commands == 1);
    // Silent host: the held value for two periods, 0 from the third, latched.
    s = b.tick();
    CHECK(s.pwm == -200);
    s = b.tick();
    CHECK(s.pwm == 0);
    CHECK((s.flags & FS_FLAG_WATCHDOG));
    CHECK(b.pwm == 0);
    b.command(100, b.last().seq);
    CHECK(b.tick().pwm == 0);  // latched until reconfigured
    b.configure(host_config(), 2);
    b.tick();
    b.command(100, b.last().seq);
    CHECK(b.tick().pwm == 100);
    // STOP: 0 at once, acknowledged, idle.
    b.to_device(FS_STOP, 9, nullptr, 0);
    fs_ack a{};
    REQUIRE(fs_ack_read(&b.last(), &a));
    CHECK(a.type == FS_STOP);
    CHECK(b.pwm == 0);
    CHECK_FALSE((b.tick().flags & FS_FLAG_RUNNING));
}

TEST_CASE("firmware onboard mode: u = -K x from the zero counts, velocities by finite differences, limits latch 0",
          "[drivers][firmware]") {
    Board b;
    fs_configure c = host_config();
    c.mode = FS_MODE_ONBOARD;
    c.velocity_window = 4;
    c.pwm_limit = 255;
    c.pendulum_limit = 1000;  // counts: 22 deg
    c.K[0] = -10.0f;
    c.K[1] = 200.0f;
    c.K[2] = -1.0f;
    c.K[3] = 20.0f;
    b.configure(c);
    const double rad = 2 * M_PI / 16384;
    // The pendulum 100 counts (2.2 deg) past upright, still: u = -200 * 100 rad-counts.
    b.pendulum_word = as5047(8192 + 100);
    fs_sample s{};
    for (int k = 0; k < 6; ++k) {
        s = b.tick();
        std::uint8_t none = 0;
        b.to_device(FS_HEARTBEAT, static_cast<std::uint16_t>(k), &none, 0);
    }
    CHECK((s.flags & FS_FLAG_ONBOARD));
    CHECK(s.pwm == static_cast<std::int16_t>(std::lround(-200.0 * 100 * rad)));  // -8 (velocities 0)
    // Moving at 10 counts a period: the velocity term over a 4-sample window.
    for (int k = 1; k <= 4; ++k) {
        b.pendulum_word = as5047(static_cast<std::uint16_t>(8192 + 100 + 10 * k));
        s = b.tick();
        std::uint8_t none = 0;
        b.to_device(FS_HEARTBEAT, 50, &none, 0);
    }
    const double x1 = 140 * rad, x3 = 10 * rad / 1e-3;
    CHECK(s.pwm == static_cast<std::int16_t>(std::lround(-(200.0 * x1 + 20.0 * x3))));
    // The arm across the wrap at 0 counts reads as a small negative angle, not 2 pi.
    b.arm_word = as5047(16384 - 20);
    s = b.tick();
    b.to_device(FS_HEARTBEAT, 51, nullptr, 0);
    // The window now spans pendulum counts 110 -> 140 (the last sample held it at 140).
    const double arm = -20 * rad, arm_rate = -20 * rad / 4e-3, pend_rate = 30 * rad / 4e-3;
    CHECK(s.pwm == static_cast<std::int16_t>(std::lround(-(-10.0 * arm + 200.0 * x1 - 1.0 * arm_rate + 20.0 * pend_rate))));
    // Past the pendulum limit: 0, latched.
    b.pendulum_word = as5047(8192 + 1200);
    s = b.tick();
    CHECK(s.pwm == 0);
    CHECK((s.flags & FS_FLAG_LIMIT));
    b.pendulum_word = as5047(8192);
    b.to_device(FS_HEARTBEAT, 52, nullptr, 0);
    CHECK(b.tick().pwm == 0);
    // No heartbeat: the watchdog, even with the limit gone after a reconfigure.
    b.configure(c, 3);
    b.tick();
    b.tick();
    s = b.tick();
    CHECK((s.flags & FS_FLAG_WATCHDOG));
    CHECK(s.pwm == 0);
}

TEST_CASE("firmware: an encoder word with bad parity keeps the last good count and is flagged", "[drivers][firmware]") {
    Board b;
    b.configure(host_config());
    b.arm_word = as5047(1234);
    CHECK(b.tick().arm == 1234);
    b.arm_word = static_cast<std::uint16_t>(as5047(4321) ^ 0x0001);
    const fs_sample s = b.tick();
    CHECK(s.arm == 1234);
    CHECK((s.flags & FS_FLAG_PARITY));
    CHECK(b.fw.parity_errors == 1);
}
