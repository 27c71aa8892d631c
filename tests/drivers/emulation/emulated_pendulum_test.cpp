// drivers/emulation/emulated_pendulum.hpp: the encoder words the firmware reads and the volts
// the H-bridge applies, against the AS5047 datasheet's word format and the furuta model.
#include "core/constants.hpp"
#include "drivers/emulation/emulated_pendulum.hpp"

#include <catch2/catch.hpp>
#include <cmath>

#include "core/plants/furuta.hpp"
#include "drivers/protocol/fulcrum_serial.h"

using fulcrum::drivers::as5047_word;
using fulcrum::drivers::EmulatedPendulum;

using fulcrum::kPi;

namespace {
constexpr double kCount = 2 * kPi / 16384;
}  // namespace

TEST_CASE("an AS5047 word carries the count with even parity in bit 15, as the protocol checks it", "[drivers][emulation]") {
    for (std::uint16_t c : {0, 1, 3, 8191, 8192, 16383}) {
        const std::uint16_t w = as5047_word(c);
        int ones = 0;
        for (int i = 0; i < 16; ++i) ones += (w >> i) & 1;
        CHECK(ones % 2 == 0);
        std::uint16_t back = 0;
        CHECK(fs_as5047_angle(w, &back));
        CHECK(back == c);
        CHECK_FALSE(fs_as5047_angle(static_cast<std::uint16_t>(w ^ 0x0004), &back));  // one bit flipped
    }
    CHECK(as5047_word(1) == 0x8001);
}

TEST_CASE("counts are the angles from the zero counts, wrapped to 14 bits", "[drivers][emulation]") {
    EmulatedPendulum p(fulcrum::core::FurutaParams{}, Eigen::Vector4d(10 * kCount, -3 * kCount, 0, 0), {100, 0});
    CHECK(p.arm_count() == 110);
    CHECK(p.pendulum_count() == 16381);  // -3 counts wraps below 0
    EmulatedPendulum q(fulcrum::core::FurutaParams{}, Eigen::Vector4d(kPi, 0, 0, 0), {16000, 8192});
    CHECK(q.arm_count() == (16000 + 8192) % 16384);
    CHECK(q.pendulum_count() == 8192);
}

TEST_CASE("the H-bridge applies v_supply pwm / 255 and the plant answers as the furuta model does", "[drivers][emulation]") {
    fulcrum::core::FurutaParams params;
    params.pwm_integer_map = 1.0;  // the firmware owns the map: the emulated bridge must not floor again
    EmulatedPendulum p(params, Eigen::Vector4d(0, kPi, 0, 0));  // hanging at rest: an equilibrium
    p.release();
    CHECK(p.advance_to(0.5));
    CHECK(p.state().norm() == Approx(kPi).margin(1e-9));
    p.set_pwm(100);
    CHECK(p.volts() == Approx(12.0 * 100 / 255));
    // From rest the arm starts as the linear model says: arm_ddot(0) = B row 3 times the volts.
    const double t0 = p.time();
    const fulcrum::core::Furuta plant(params);
    Eigen::VectorXd x0 = p.state(), u(1);
    u << p.volts();
    const double arm_ddot = plant.derivatives(x0, u)(2);
    const double h = 1e-3;
    CHECK(p.advance_to(t0 + h));
    CHECK(p.state()(2) == Approx(arm_ddot * h).epsilon(0.02));
    CHECK(arm_ddot > 0);  // positive volts turn the arm positive
    p.set_pwm(-400);
    CHECK(p.pwm() == -255);
}

TEST_CASE("a new pendulum is held where it was put until released, then falls as the model says", "[drivers][emulation]") {
    EmulatedPendulum p(fulcrum::core::FurutaParams{}, Eigen::Vector4d(0, 2 * kPi / 180, 0, 0));
    CHECK(p.held());
    CHECK(p.advance_to(0.3));  // the hand holds it through 0.3 s
    CHECK(p.time() == Approx(0.3));
    CHECK(p.state()(1) == Approx(2 * kPi / 180));
    CHECK(p.state()(3) == 0.0);
    p.release();
    CHECK(p.advance_to(0.4));
    CHECK(p.time() == Approx(0.4));
    // Upright is unstable (open-loop pole 10.2 /s, seed 001): 0.1 s later it has tilted further.
    CHECK(p.state()(1) > 2 * kPi / 180 * 1.2);
}
