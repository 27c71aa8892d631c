#include "core/plants/furuta.hpp"

#include <algorithm>
#include <cmath>
#include <type_traits>
#include <unsupported/Eigen/AutoDiff>

#include "core/control/checks.hpp"
#include "core/control/errors.hpp"
#include "core/plants/plant_support.hpp"

namespace fulcrum::core {

namespace {

using plant_support::Jet;
constexpr double kPi = 3.14159265358979323846;
constexpr double kFullDuty = 255.0;  // 8-bit analogWrite

// Mass matrix and generalized forces on any scalar (double, or Jet for exact Jacobians).
template <class S>
struct Terms {
    S M11, M12, M22, tau1, tau2;
};

// P: FurutaParams, or ParamsOf<Sensitivity> for identification (T is its scalar).
template <class S, class P>
Terms<S> terms(const P& p, const S& a, const S& phid, const S& ad, const S& u) {
    using std::cos;
    using std::sin;
    using T = std::decay_t<decltype(p.l_p)>;
    // Listing 3.2 is reproduced only with J_p about the pendulum's COM (docs/models.md,
    // "Furuta"), so the pivot inertia is J_p + M_p l_p^2; the sin^2 coefficient is that of the
    // full rigid rod, which does not change A or B.
    const T J_pp = p.J_p + p.m_p * p.l_p * p.l_p;
    const T c_rl = p.m_p * p.r * p.l_p;
    const S s = sin(a), c = cos(a);
    const S tau_m = p.K_t * (u - p.K_m * phid) / p.R_m;
    Terms<S> t;
    t.M11 = p.J_eq + p.m_p * p.r * p.r + J_pp * s * s;
    t.M12 = -c_rl * c;
    t.M22 = S(J_pp);
    t.tau1 = tau_m - p.B_eq * phid - 2.0 * J_pp * s * c * phid * ad - c_rl * s * ad * ad;
    t.tau2 = -p.B_p * ad + J_pp * s * c * phid * phid + p.m_p * p.g * p.l_p * s;
    return t;
}

template <class S, class P>
Eigen::Matrix<S, 4, 1> dynamics(const P& p, const Eigen::Matrix<S, 4, 1>& x, const S& u) {
    const Terms<S> t = terms<S>(p, x(1), x(2), x(3), u);
    const S det = t.M11 * t.M22 - t.M12 * t.M12;  // > 0: M is an inertia matrix
    Eigen::Matrix<S, 4, 1> dx;
    dx << x(2), x(3), (t.M22 * t.tau1 - t.M12 * t.tau2) / det, (t.M11 * t.tau2 - t.M12 * t.tau1) / det;
    return dx;
}

// The dynamics' parameters on the identification scalar, declared in kFields order so that
// aggregate initialization from theta (parameters() order) puts each where it belongs; the
// input path's fields (v_supply, pwm_min_offset, pwm_integer_map: the last three) are not in
// the smooth model. tests/core/plants/sensitivity_test.cpp checks every direction.
// How many of kFields the smooth model has (kFields minus the input path: the last three fields).
constexpr std::size_t kSmoothFields = 11;
template <class S>
struct ParamsOf {
    S m_p, l_p, r, J_eq, J_p, B_eq, B_p, R_m, K_t, K_m, g;
};
static_assert(sizeof(ParamsOf<double>) == kSmoothFields * sizeof(double), "kSmoothFields counts ParamsOf's fields");

// ---- parameter table
using plant_support::Domain;
using Field = plant_support::Field<FurutaParams>;

const Field kFields[] = {
    {"m_p", &FurutaParams::m_p, "kg", "pendulum mass M_p (seed 001 Listing 3.1)", Domain::Positive},
    {"l_p", &FurutaParams::l_p, "m", "pendulum pivot to COM l_p (Listing 3.1)", Domain::Positive},
    {"r", &FurutaParams::r, "m", "motor axis to pendulum pivot (Listing 3.1)", Domain::Positive},
    {"J_eq", &FurutaParams::J_eq, "kg m^2", "arm inertia about the motor axis without pendulum (Listing 3.1)", Domain::Positive},
    {"J_p", &FurutaParams::J_p, "kg m^2", "pendulum inertia about its COM (Listing 3.1; its comment says pivot)", Domain::Positive},
    {"B_eq", &FurutaParams::B_eq, "N m s/rad", "arm viscous damping (Listing 3.1: 0)", Domain::NonNegative},
    {"B_p", &FurutaParams::B_p, "N m s/rad", "pendulum viscous damping (Listing 3.1: 0)", Domain::NonNegative},
    {"R_m", &FurutaParams::R_m, "ohm", "armature resistance (Listing 3.1)", Domain::Positive},
    {"K_t", &FurutaParams::K_t, "N m/A", "motor torque constant (Listing 3.1)", Domain::Positive},
    {"K_m", &FurutaParams::K_m, "V s/rad", "back-EMF constant (Listing 3.1); 0 removes the back-EMF", Domain::NonNegative},
    {"g", &FurutaParams::g, "m/s^2", "gravitational acceleration", Domain::Positive},
    {"v_supply", &FurutaParams::v_supply, "V", "H-bridge supply, full duty (Listing 3.6 maps 0-12 V to 0-255)", Domain::Positive},
    {"pwm_min_offset", &FurutaParams::pwm_min_offset, "counts", "minimum PWM duty while driven, 0-255 (Listing 3.6; no value in the seed)", Domain::Duty},
    {"pwm_integer_map", &FurutaParams::pwm_integer_map, "-", "1: Arduino integer map(), whole volts; 0: ideal 8-bit map (Listing 3.6)", Domain::Flag},
};

}  // namespace

Furuta::Furuta(FurutaParams params) : p_(params) {
    plant_support::check_all(kFields, p_);
}

std::vector<std::string> Furuta::state_names() const { return {"arm", "pendulum", "arm_dot", "pendulum_dot"}; }
std::vector<std::string> Furuta::state_units() const { return {"rad", "rad", "rad/s", "rad/s"}; }

Eigen::VectorXd Furuta::derivatives(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const {
    plant_support::check_sizes(x, u);
    return rates(x, u);
}

// The integrators' path: sizes only (a wrong size would read out of bounds); the values are
// the integrator's own and their finiteness is the run's result, checked where it is reported.
void Furuta::derivatives_into(const Eigen::VectorXd& x, const Eigen::VectorXd& u, Eigen::VectorXd& dx) const {
    if (x.size() != 4 || u.size() != 1) plant_support::check_sizes(x, u);
    dx = rates(x, u);
}

void Furuta::derivatives_sensitive(const Sensitivity* x, const Sensitivity& u, const Sensitivity* theta,
                                   Sensitivity* dx) const {
    plant_support::sensitive_rates<ParamsOf<Sensitivity>, kSmoothFields>(
        x, u, theta, dx, [](const auto& p, const auto& xs, const auto& us) { return dynamics<Sensitivity>(p, xs, us); });
}

Eigen::Vector4d Furuta::rates(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const {
    const Eigen::Vector4d xs = x;
    return dynamics<double>(p_, xs, u(0));
}

StateSpace Furuta::linearize(const Eigen::VectorXd& x0, const Eigen::VectorXd& u0) const {
    return plant_support::linearize([this](const auto& x, const auto& u) { return dynamics<Jet>(p_, x, u); }, x0, u0,
                                    measured_states());
}

double Furuta::energy(const Eigen::VectorXd& x) const {
    require_shape("x", x, 4, 1);
    const Terms<double> t = terms<double>(p_, x(1), x(2), x(3), 0.0);
    const double T = 0.5 * (t.M11 * x(2) * x(2) + 2.0 * t.M12 * x(2) * x(3) + t.M22 * x(3) * x(3));
    return T + p_.m_p * p_.g * p_.l_p * std::cos(x(1));
}

void Furuta::enforce_limits(Eigen::VectorXd& x) const {
    // Runs after every integration step: a size test, not the string-building checks.
    if (x.size() != 4) require_shape("x", x, 4, 1);
    x(1) = wrap_pi(x(1));  // pendulum to (-pi, pi], as Listing 3.4 wraps to (-180, 180] deg
}

Eigen::VectorXd Furuta::operating_point(const std::string& name) const {
    return plant_support::rotary_operating_point(name, "Furuta pendulum");
}

std::vector<PlantParameter> Furuta::parameters() const { return plant_support::list(kFields, p_); }

void Furuta::set_parameter(const std::string& name, double value) {
    plant_support::set(kFields, p_, name, value, "Furuta");
}

Eigen::VectorXd Furuta::quantization_steps() const {
    Eigen::VectorXd q = Eigen::VectorXd::Zero(4);
    q(0) = q(1) = 2.0 * kPi / 16384.0;  // 14-bit SPI encoders
    return q;
}

Eigen::VectorXd Furuta::actuate(const Eigen::VectorXd& u_volts) const {
    require_shape("u", u_volts, 1, 1);
    require_finite("u", u_volts);
    const double u = u_volts(0);
    const double mag = std::abs(u);
    // Listing 3.6: map(|u|, 0, 12, 0, 255) then max(duty, offset), then constrain(0, 255).
    // Arduino's map() works on long, so a float u is truncated to whole volts first
    // (duty 0, 21, 42, ..., 233, 255); the ideal map keeps the 8-bit resolution.
    double duty = p_.pwm_integer_map != 0.0 ? std::floor(std::floor(mag) * kFullDuty / 12.0)
                                            : std::round(mag * kFullDuty / 12.0);
    duty = std::clamp(std::max(duty, p_.pwm_min_offset), 0.0, kFullDuty);
    // u > 0 drives motor_B, everything else (u == 0 included) motor_A: the listing's if/else.
    const double sign = u > 0.0 ? 1.0 : -1.0;
    Eigen::VectorXd out(1);
    out(0) = duty == 0.0 ? 0.0 : sign * p_.v_supply * duty / kFullDuty;
    return out;
}

PlantFacts Furuta::facts() const {
    PlantFacts f = plant_support::rotary_facts(*this);
    f.swing_up = false;
    f.swing_up_reason = "the energy swing-up computes its voltage from the motor and arm parameters (L_r, J_r, R_m, "
                        "k_t), which the Arduino rig's model does not have; its catch range still applies";
    // Seed 001's final weights (Q = diag(1200, 2000, 20, 100), R = 1); poles near its closed loop.
    f.default_poles = {{-3, 3}, {-3, -3}, {-15, 0}, {-20, 0}};
    f.default_Q_diag = Eigen::Vector4d(1200, 2000, 20, 100);
    f.default_R = 1.0;
    f.default_observer_poles = {{-60, 0}, {-70, 0}, {-80, 0}, {-90, 0}};
    f.schematic = "furuta";
    // Seed 001, chapter 7: the runs succeed with steady-state spreads "well within the required
    // bounds (theta_spread < 60 deg, alpha_spread < 6 deg)", theta the arm and alpha the
    // pendulum; its numbers (section 6.3: 28.79 and 5.52 deg in run 1) meet them as RMS-4
    // spreads, the measure it calls the one that "captures the steady state spread".
    f.checks.push_back({"spread.arm", "RMS-4 spread of the arm < 60 deg", "spread.arm.rms4", 60.0, "deg",
                        "seed 001, chapter 7 (spreads of section 6.2)"});
    f.checks.push_back({"spread.pendulum", "RMS-4 spread of the pendulum < 6 deg", "spread.pendulum.rms4", 6.0, "deg",
                        "seed 001, chapter 7 (spreads of section 6.2)"});
    // Seed 001's rig is the Arduino Mega over USB serial. Its envelope: past 20 deg the
    // pendulum cannot be caught with 12 V, and the arm's cable allows about a quarter turn.
    f.drivers = {"serial"};
    f.safety_envelope_deg = {{"arm", 90.0}, {"pendulum", 20.0}};
    return f;
}

}  // namespace fulcrum::core
