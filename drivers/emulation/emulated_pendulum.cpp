#include "drivers/emulation/emulated_pendulum.hpp"

#include <algorithm>
#include <cmath>

namespace fulcrum::drivers {

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kCountsPerRad = 16384.0 / (2.0 * kPi);
constexpr double kMaxStep_s = 1e-4;

std::uint16_t count_of(double angle, std::uint16_t zero) {
    const long c = std::lround(angle * kCountsPerRad) + zero;
    return static_cast<std::uint16_t>(((c % 16384) + 16384) % 16384);
}
}  // namespace

std::uint16_t as5047_word(std::uint16_t count) {
    count &= 0x3FFF;
    int ones = 0;
    for (int i = 0; i < 15; ++i) ones += (count >> i) & 1;
    return static_cast<std::uint16_t>(count | ((ones & 1) << 15));
}

EmulatedPendulum::EmulatedPendulum(const core::FurutaParams& params, const Eigen::Vector4d& x0, EncoderZeros zeros)
    : zeros_(zeros), v_supply_(params.v_supply), u_(Eigen::VectorXd::Zero(1)) {
    // The H-bridge applies the PWM it is given: the firmware (or the host) owns Listing 3.6's
    // map from volts to counts, so the plant's own input path must not map a second time.
    core::FurutaParams p = params;
    p.pwm_integer_map = 0.0;
    p.pwm_min_offset = 0.0;
    const core::Furuta plant(p);
    core::SimulatedRigConfig rc;
    rc.integrator = core::Integrator::rk4;
    rc.ideal_sensors = true;
    rc.quantize = false;
    rc.saturation_v.reset();
    // At most 0.1 ms per RK4 step whatever the caller's stride (the harness may advance by one
    // emulated period at a time).
    rig_ = std::make_unique<core::SimulatedRig>(plant, rc, x0, kMaxStep_s);
    rig_->configure();
    rig_->activate();
    rig_->write(0.0, kMaxStep_s, u_);
}

void EmulatedPendulum::set_pwm(int pwm) {
    pwm_ = std::clamp(pwm, -255, 255);
    u_(0) = volts();
    rig_->write(rig_->time(), kMaxStep_s, u_);
}

double EmulatedPendulum::volts() const { return v_supply_ * pwm_ / 255.0; }

bool EmulatedPendulum::advance_to(double t_s) {
    if (held_) {
        if (t_s > time()) held_s_ += t_s - time();
        return true;
    }
    // In steps of at most kMaxStep_s, so one call may cover any stretch of emulated time.
    const double t_plant = t_s - held_s_;
    while (rig_->time() < t_plant - 1e-12) {
        const double next = std::min(t_plant, rig_->time() + kMaxStep_s);
        if (rig_->read(next, kMaxStep_s) != core::RigStatus::ok) return false;
    }
    return rig_->state().allFinite();
}

std::uint16_t EmulatedPendulum::arm_count() const { return count_of(state()(0), zeros_.arm); }
std::uint16_t EmulatedPendulum::pendulum_count() const { return count_of(state()(1), zeros_.pendulum); }

}  // namespace fulcrum::drivers
