#include "core/plants/qube.hpp"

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

// Mass matrix and generalized forces, on any scalar (double for simulation, Jet for exact
// Jacobians). Seed 003 writes the pendulum angle theta = 0 hanging; substituting
// theta = pendulum + pi flips cos and sin, which gives the negative off-diagonal and the
// destabilizing gravity term below (docs/models.md, "QUBE").
template <class S>
struct Terms {
    S M11, M12, M22, tau1, tau2;
};

// P: QubeParams, or ParamsOf<Sensitivity> for identification (T is its scalar).
template <class S, class P>
Terms<S> terms(const P& p, const S& a, const S& phid, const S& ad, const S& u) {
    using std::cos;
    using std::sin;
    using T = std::decay_t<decltype(p.L_p)>;
    const T l = 0.5 * p.L_p;
    const T J_pp = p.J_p + p.m_p * l * l;
    const T c_rl = p.m_p * p.L_r * l;
    const S s = sin(a), c = cos(a);
    // DC motor with the voltage as input: seed 003 eq. (10) writes K_m K_u for the back-EMF
    // coefficient; it is k_t k_m / R_m.
    const S tau_m = p.k_t * (u - p.k_m * phid) / p.R_m;
    Terms<S> t;
    t.M11 = p.J_r + p.m_p * p.L_r * p.L_r + J_pp * s * s;
    t.M12 = -c_rl * c;
    t.M22 = S(J_pp);
    t.tau1 = tau_m - p.b_r * phid - 2.0 * J_pp * s * c * phid * ad - c_rl * s * ad * ad;
    t.tau2 = -p.b_p * ad + J_pp * s * c * phid * phid + p.m_p * p.g * l * s;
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
// dead-zone edges (the input path, the last two fields) are not in the smooth model.
// tests/core/plants/sensitivity_test.cpp checks every direction against finite differences.
// How many of kFields the smooth model has (kFields minus the dead-zone edges: the last two fields).
constexpr std::size_t kSmoothFields = 11;
template <class S>
struct ParamsOf {
    S L_r, m_p, L_p, J_r, J_p, b_r, b_p, R_m, k_t, k_m, g;
};
static_assert(sizeof(ParamsOf<double>) == kSmoothFields * sizeof(double), "kSmoothFields counts ParamsOf's fields");

// ---- parameter table
using plant_support::Domain;
using Field = plant_support::Field<QubeParams>;

const Field kFields[] = {
    {"L_r", &QubeParams::L_r, "m", "arm length, motor axis to pendulum pivot (Quanser)", Domain::Positive},
    {"m_p", &QubeParams::m_p, "kg", "pendulum mass (Quanser)", Domain::Positive},
    {"L_p", &QubeParams::L_p, "m", "pendulum length, COM at L_p/2 (Quanser)", Domain::Positive},
    {"J_r", &QubeParams::J_r, "kg m^2", "arm inertia about the motor axis without pendulum (Quanser file: m_r L_r^2/12)", Domain::Positive},
    {"J_p", &QubeParams::J_p, "kg m^2", "pendulum inertia about its COM (Quanser file: m_p L_p^2/12)", Domain::Positive},
    {"b_r", &QubeParams::b_r, "N m s/rad", "arm viscous damping (seed 003 Table 4.6; Quanser file 0.0015)", Domain::NonNegative},
    {"b_p", &QubeParams::b_p, "N m s/rad", "pendulum viscous damping (seed 003 Table 4.6; Quanser file 0.0005)", Domain::NonNegative},
    {"R_m", &QubeParams::R_m, "ohm", "armature resistance (Quanser)", Domain::Positive},
    {"k_t", &QubeParams::k_t, "N m/A", "motor torque constant (Quanser)", Domain::Positive},
    {"k_m", &QubeParams::k_m, "V s/rad", "back-EMF constant (Quanser); 0 removes the back-EMF", Domain::NonNegative},
    {"g", &QubeParams::g, "m/s^2", "gravitational acceleration", Domain::Positive},
    {"dead_zone_pos_v", &QubeParams::dead_zone_pos_v, "V", "motor dead zone upper edge, 0 = off (seed 003 Table 3.3: about +0.10 V)", Domain::NonNegative},
    {"dead_zone_neg_v", &QubeParams::dead_zone_neg_v, "V", "motor dead zone lower edge, 0 = off (seed 003 Table 3.3: about -0.12 V)", Domain::NonPositive},
};

}  // namespace

QubeParams QubeParams::set(const std::string& name) {
    QubeParams p;
    if (name == "default") return p;
    if (name == "quanser") {
        p.b_r = 0.0015;
        p.b_p = 0.0005;
        return p;
    }
    throw ValueError("parameter_set", "unknown QUBE parameter set \"" + name + "\"; known: default, quanser");
}

Qube::Qube(QubeParams params) : p_(params) {
    plant_support::check_all(kFields, p_);
}

std::vector<std::string> Qube::state_names() const { return {"arm", "pendulum", "arm_dot", "pendulum_dot"}; }
std::vector<std::string> Qube::state_units() const { return {"rad", "rad", "rad/s", "rad/s"}; }

Eigen::VectorXd Qube::derivatives(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const {
    plant_support::check_sizes(x, u);
    return rates(x, u);
}

// The integrators' path: sizes only (a wrong size would read out of bounds); the values are
// the integrator's own and their finiteness is the run's result, checked where it is reported.
void Qube::derivatives_into(const Eigen::VectorXd& x, const Eigen::VectorXd& u, Eigen::VectorXd& dx) const {
    if (x.size() != 4 || u.size() != 1) plant_support::check_sizes(x, u);
    dx = rates(x, u);
}

void Qube::derivatives_sensitive(const Sensitivity* x, const Sensitivity& u, const Sensitivity* theta,
                                 Sensitivity* dx) const {
    plant_support::sensitive_rates<ParamsOf<Sensitivity>, kSmoothFields>(
        x, u, theta, dx, [](const auto& p, const auto& xs, const auto& us) { return dynamics<Sensitivity>(p, xs, us); });
}

Eigen::Vector4d Qube::rates(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const {
    const Eigen::Vector4d xs = x;
    return dynamics<double>(p_, xs, u(0));
}

StateSpace Qube::linearize(const Eigen::VectorXd& x0, const Eigen::VectorXd& u0) const {
    return plant_support::linearize([this](const auto& x, const auto& u) { return dynamics<Jet>(p_, x, u); }, x0, u0,
                                    measured_states());
}

double Qube::energy(const Eigen::VectorXd& x) const {
    require_shape("x", x, 4, 1);
    const Terms<double> t = terms<double>(p_, x(1), x(2), x(3), 0.0);
    const double T = 0.5 * (t.M11 * x(2) * x(2) + 2.0 * t.M12 * x(2) * x(3) + t.M22 * x(3) * x(3));
    return T + p_.m_p * p_.g * 0.5 * p_.L_p * std::cos(x(1));
}

void Qube::enforce_limits(Eigen::VectorXd& x) const {
    // Runs after every integration step: a size test, not the string-building checks.
    if (x.size() != 4) require_shape("x", x, 4, 1);
    x(1) = wrap_pi(x(1));  // pendulum to (-pi, pi]
}

Eigen::VectorXd Qube::operating_point(const std::string& name) const {
    return plant_support::rotary_operating_point(name, "QUBE");
}

std::vector<PlantParameter> Qube::parameters() const { return plant_support::list(kFields, p_); }

void Qube::set_parameter(const std::string& name, double value) {
    plant_support::set(kFields, p_, name, value, "QUBE");
}

Eigen::VectorXd Qube::quantization_steps() const {
    Eigen::VectorXd q = Eigen::VectorXd::Zero(4);
    q(0) = q(1) = 2.0 * kPi / 2048.0;  // 512 lines x 4 (quadrature) per revolution
    return q;
}

Eigen::VectorXd Qube::actuate(const Eigen::VectorXd& u_volts) const {
    require_shape("u", u_volts, 1, 1);
    Eigen::VectorXd u = u_volts;
    // Seed 003 section 3.3 measured the dead zone in its normalized command (+0.0025 / -0.003);
    // with V_m = k_u u, k_u = 40, that is +0.10 / -0.12 V. Inside it the motor does not move,
    // outside it gets the full voltage (no offset), which is how the seed describes it.
    if (u(0) > p_.dead_zone_neg_v && u(0) < p_.dead_zone_pos_v) u(0) = 0.0;
    return u;
}

PlantFacts Qube::facts() const {
    PlantFacts f = plant_support::rotary_facts(*this);
    f.swing_up = true;  // core/runtime/swing_up: the voltage from the QUBE's own arm dynamics
    // Seed 003: the placement of section 5.3.1 and the LQR weights of section 5.3.2.
    f.default_poles = {{-2.8, 2.856}, {-2.8, -2.856}, {-30, 0}, {-40, 0}};
    f.default_Q_diag = Eigen::Vector4d(5e9, 1e3, 1e6, 1e2);
    f.default_R = 5e12;
    f.default_observer_poles = {{-80, 0}, {-90, 0}, {-100, 0}, {-110, 0}};
    f.schematic = "qube";
    // Seed 003 sets no balance requirement (its t_s = 2 s, t_r = 0.5 s and 5 % overshoot are
    // for the arm's step, section 5.3.1): a QUBE run is judged by the stays-balanced check alone.
    return f;
}

}  // namespace fulcrum::core
