#pragma once
// The Arduino pendulum's hardware as its firmware sees it (seed 001, Listings 3.4-3.6): two
// 14-bit AS5047 encoders and an 8-bit PWM H-bridge with a direction pin, with Fulcrum's furuta
// plant behind them. The virtual device (drivers/virtual) and the simavr harness
// (tests/drivers/arduino) both put it behind their emulated pins; the firmware never knows.
//
//   count(angle) = (zero + round(angle / q)) mod 2^14,   q = 2 pi / 16384 rad
//   word(count)  = count | even parity of bits 0..14 in bit 15   (AS5047 ANGLECOM answer)
//   volts(pwm)   = v_supply pwm / 255                 (pwm signed by the direction pin)
// advance_to(t) integrates the plant from its time to t [s] (RK4, 0.1 ms steps at most) with
// the PWM of the last set_pwm held.
#include <Eigen/Dense>
#include <cstdint>
#include <memory>

#include "core/plants/furuta.hpp"
#include "core/runtime/simulated_rig.hpp"

namespace fulcrum::drivers {

// The encoders' counts at angle 0 (arm straight, pendulum upright): where the magnets sit.
struct EncoderZeros {
    std::uint16_t arm = 0;
    std::uint16_t pendulum = 0;
};

// An AS5047 word: the 14-bit count with even parity over bits 0..14 in bit 15.
std::uint16_t as5047_word(std::uint16_t count);

class EmulatedPendulum {
public:
    // x0 = (arm, pendulum, arm_dot, pendulum_dot) [rad, rad/s]. Throws core::Error for a bad x0.
    EmulatedPendulum(const core::FurutaParams& params, const Eigen::Vector4d& x0, EncoderZeros zeros = {});
    EmulatedPendulum(const EmulatedPendulum&) = delete;
    EmulatedPendulum& operator=(const EmulatedPendulum&) = delete;

    // The PWM the H-bridge applies from now on, signed by the direction pin, |pwm| <= 255.
    void set_pwm(int pwm);
    int pwm() const { return pwm_; }
    double volts() const;
    // Integrates to t_s [s] (never back); false when the state stopped being finite. While
    // held, time passes and the state stays (at rest where it is).
    bool advance_to(double t_s);
    double time() const { return rig_->time() + held_s_; }
    // The student's hand: until a run starts, the rig is held where it was put (x0), as on the
    // bench before the Run button; release() lets go. New pendulums start held.
    void release() { held_ = false; }
    bool held() const { return held_; }
    const Eigen::VectorXd& state() const { return rig_->state(); }
    std::uint16_t arm_count() const;
    std::uint16_t pendulum_count() const;
    std::uint16_t arm_word() const { return as5047_word(arm_count()); }
    std::uint16_t pendulum_word() const { return as5047_word(pendulum_count()); }
    const EncoderZeros& zeros() const { return zeros_; }

private:
    std::unique_ptr<core::SimulatedRig> rig_;
    EncoderZeros zeros_;
    double v_supply_;
    int pwm_ = 0;
    Eigen::VectorXd u_;
    bool held_ = true;
    double held_s_ = 0.0;  // time spent held, not integrated
};

}  // namespace fulcrum::drivers
