#pragma once
// Energy swing-up with the catch switch for the rotary pendulums (seed 003 section 5.4;
// Astrom & Furuta 2000). docs/models.md, "QUBE swing-up", says what changed from 003 eq. (47)
// and why. Outside the catch range the law commands the acceleration of the pendulum's pivot
// (the arm tip), in m/s^2:
//   a   = sat_{a_max}(k_e (E_r - E) sgn(pendulum_dot h)) - k_arm arm - k_arm_dot arm_dot,
//   E   = J_pivot pendulum_dot^2 / 2 + mgl (1 + cos pendulum),  E_r = energy_ratio 2 mgl,
//   h   = d(pendulum_ddot)/d(arm_ddot) at the current state (by the plant model; on the QUBE
//         m_p L_r l cos(pendulum) / J_pivot), so dE/dt = J_pivot pendulum_dot h arm_ddot
//         (+ the small pendulum-friction and centrifugal terms) > 0 while E < E_r: the sign
//         003 eq. (47) printed pumps the wrong way in Fulcrum's frame;
// and turns it into volts
//   voltage = model:  u = (a / arm_radius - f0) / g, the plant's arm_ddot = f0(x) + g(x) u
//                     solved for u (back-EMF, arm friction, coupling and Coriolis terms all
//                     compensated: the "arm-acceleration reference");
//   voltage = linear: u = volts_per_accel a + backemf_v_per_rad_s arm_dot (003 eq. 47's map).
// Catch switch with hysteresis: balance by state feedback once |pendulum| <= catch_rad (and,
// if max_catch_speed > 0, |pendulum_dot| <= max_catch_speed), and keep balancing while
// |pendulum| <= max(release_rad, catch_rad); outside, swing up again.
// The measured pendulum angle is unwrapped before the estimator, so a velocity filter does not
// see the 2 pi jump when the pendulum hangs at +-pi (the controller wraps it back).
#include <memory>

#include "core/runtime/controller.hpp"

namespace fulcrum::core {

struct SwingUpConfig {
    enum class Voltage { model, linear };
    double k_e = 1000.0;               // (m/s^2) per J
    double a_max = 5.0;                // m/s^2, pivot acceleration of the energy pump
    double energy_ratio = 1.1;         // E_r = energy_ratio 2 mgl
    double k_arm = 3.0;                // (m/s^2) per rad of arm: keeps the arm from winding up
    double k_arm_dot = 0.3;            // (m/s^2) per rad/s of arm_dot
    double release_rad = 0.5235987755982988;  // 30 deg: balance kept while |pendulum| <= this
    double max_catch_speed = 0.0;      // rad/s; 0: no speed condition on the catch
    Voltage voltage = Voltage::model;
    double arm_radius = 0.085;         // m, motor axis to pendulum pivot (a / arm_radius = arm_ddot)
    double volts_per_accel = 1.0;      // V per m/s^2 (voltage = linear)
    double backemf_v_per_rad_s = 0.0;  // V per rad/s of arm_dot (voltage = linear)
    double J_pivot = 0.0, mgl = 0.0;   // pendulum inertia about its pivot [kg m^2], m g l [J]
    Eigen::Index arm = 0, arm_dot = 2, pendulum = 1, pendulum_dot = 3;
};

// The pump part of the law alone (no arm terms, no saturation by the rig): the pivot
// acceleration [m/s^2] for the energy E [J], the reference E_r and the sign of pendulum_dot h.
double swing_up_pump(const SwingUpConfig& s, double E, double E_r, double pd_h);

// Balance by `balance` inside its catch range (balance.catch_rad > 0), swing up outside.
std::unique_ptr<Controller> make_swing_up(StateFeedbackConfig balance, SwingUpConfig swing,
                                          std::unique_ptr<StateEstimator> estimator, const Plant& plant, double Ts);

}  // namespace fulcrum::core
