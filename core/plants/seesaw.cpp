#include "core/plants/seesaw.hpp"

#include <cmath>
#include <unsupported/Eigen/AutoDiff>

#include "core/control/checks.hpp"
#include "core/control/errors.hpp"
#include "core/plants/plant_support.hpp"

namespace fulcrum::core {

namespace {

using plant_support::Jet;

// Mass matrix and generalized forces of the free model (seed 000 eqs. (10), (12), (21)), on
// any scalar so that the same code gives the values and, on Jets, the exact Jacobians.
template <class S>
struct Free {
    S M11, M12, M22, tau1, tau2;
};

template <class S>
Free<S> free_model(const SeesawParams& p, const S& xc, const S& th, const S& xd, const S& thd,
                   const S& u) {
    using std::cos;
    using std::sin;
    const double Jd = p.J_sw + p.m_d * (p.D_t * p.D_t + p.x_d * p.x_d);
    const double H = p.m_c * p.D_t + p.m_sw * p.D_c + p.m_d * p.D_t;
    const S s = sin(th), c = cos(th);
    const S F_c = p.alpha_u() * u - p.beta() * xd;  // eq. (21): back-EMF acts even at u = 0
    Free<S> f;
    f.M11 = S(p.m_c);
    f.M12 = S(-p.m_c * p.D_t);
    f.M22 = Jd + p.m_c * p.D_t * p.D_t + p.m_c * xc * xc;
    // Seed 000 pairs Q_1/Q_2 with the wrong coordinates in its text (docs/models.md, typos):
    // the cart gets F_c - B_c x_c_dot, the arm -B_sw theta_dot.
    f.tau1 = F_c - p.B_c * xd + p.m_c * xc * thd * thd - p.m_c * p.g * s;
    f.tau2 = -p.B_sw * thd - 2.0 * p.m_c * xc * xd * thd - p.g * c * (p.m_c * xc + p.m_d * p.x_d) +
             p.g * H * s;
    return f;
}

// [q_ddot] = M^-1 tau by the 2x2 closed form; det = m_c (J' + m_c x_c^2) > 0.
template <class S>
Eigen::Matrix<S, 4, 1> free_derivatives(const SeesawParams& p, const Eigen::Matrix<S, 4, 1>& x, const S& u) {
    const Free<S> f = free_model<S>(p, x(0), x(1), x(2), x(3), u);
    const S det = f.M11 * f.M22 - f.M12 * f.M12;
    Eigen::Matrix<S, 4, 1> dx;
    dx << x(2), x(3), (f.M22 * f.tau1 - f.M12 * f.tau2) / det, (f.M11 * f.tau2 - f.M12 * f.tau1) / det;
    return dx;
}

double sign_of(double v) { return v > 0.0 ? 1.0 : -1.0; }


// ---- parameter table
using plant_support::Domain;
using Field = plant_support::Field<SeesawParams>;

const Field kFields[] = {
    {"m_c", &SeesawParams::m_c, "kg", "cart plus cart weight M_c + M_w (seed 000 Table 2)", Domain::Positive},
    {"m_sw", &SeesawParams::m_sw, "kg", "seesaw and track mass (seed 000 Table 1)", Domain::Positive},
    {"J_sw", &SeesawParams::J_sw, "kg m^2", "seesaw inertia about the pivot, as eq. (10) uses it (Table 1)", Domain::Positive},
    {"D_t", &SeesawParams::D_t, "m", "pivot to track (seed 000 Table 1)", Domain::Positive},
    {"D_c", &SeesawParams::D_c, "m", "pivot to seesaw CG, positive above the pivot (Table 1)", Domain::Finite},
    {"B_c", &SeesawParams::B_c, "N s/m", "cart viscous damping B_eq,w (Table 2)", Domain::NonNegative},
    {"B_sw", &SeesawParams::B_sw, "N m s/rad", "pivot viscous damping (Table 1, ~0)", Domain::NonNegative},
    {"g", &SeesawParams::g, "m/s^2", "gravitational acceleration", Domain::Positive},
    {"eta_m", &SeesawParams::eta_m, "-", "motor efficiency (Table 2)", Domain::Fraction},
    {"eta_g", &SeesawParams::eta_g, "-", "gearbox efficiency (Table 2)", Domain::Fraction},
    {"K_t", &SeesawParams::K_t, "N m/A", "motor torque constant (Table 2)", Domain::Positive},
    {"K_m", &SeesawParams::K_m, "V s/rad", "back-EMF constant K_b (Table 2); 0 removes the back-EMF", Domain::NonNegative},
    {"K_g", &SeesawParams::K_g, "-", "planetary gearbox ratio (Table 2)", Domain::Positive},
    {"R_m", &SeesawParams::R_m, "ohm", "armature resistance (Table 2)", Domain::Positive},
    {"r_mp", &SeesawParams::r_mp, "m", "motor pinion radius (Table 2)", Domain::Positive},
    {"m_d", &SeesawParams::m_d, "kg", "disturbance point mass fixed on the track (seed 000 section 6; 0 = none)", Domain::NonNegative},
    {"x_d", &SeesawParams::x_d, "m", "track coordinate of m_d (default the right end, L_t/2)", Domain::Finite},
    {"theta_lim", &SeesawParams::theta_lim, "rad", "ground contact angle, 12.16 deg (seed 000 code and initial state)", Domain::Angle},
    {"x_lim", &SeesawParams::x_lim, "m", "cart end stops, T_c/2 (Table 2)", Domain::Positive},
};

}  // namespace

double SeesawParams::alpha_u() const { return eta_m * eta_g * K_t * K_g / (R_m * r_mp); }
double SeesawParams::beta() const { return eta_m * eta_g * K_t * K_m * K_g * K_g / (R_m * r_mp * r_mp); }

Seesaw::Seesaw(SeesawParams params) : p_(params) {
    plant_support::check_all(kFields, p_);
    k_ = coefficients(p_);
}

// Each product is the leading part of free_model's expression, evaluated in the same order
// (C++ groups a * b * c as (a * b) * c and a + b + c as (a + b) + c), so the rates below are
// the free model's to the last bit (a run's samples are unchanged by this cache).
Seesaw::Coefficients Seesaw::coefficients(const SeesawParams& p) {
    const double Jd = p.J_sw + p.m_d * (p.D_t * p.D_t + p.x_d * p.x_d);
    const double H = p.m_c * p.D_t + p.m_sw * p.D_c + p.m_d * p.D_t;
    Coefficients k;
    k.alpha_u = p.alpha_u();
    k.beta = p.beta();
    k.M12 = -p.m_c * p.D_t;
    k.M12_sq = k.M12 * k.M12;
    k.M22_0 = Jd + p.m_c * p.D_t * p.D_t;
    k.m_c_g = p.m_c * p.g;
    k.two_m_c = 2.0 * p.m_c;
    k.m_d_x_d = p.m_d * p.x_d;
    k.g_H = p.g * H;
    k.neg_B_sw = -p.B_sw;
    return k;
}

// free_derivatives<double>(p_, x, u) with the constant products taken from k_.
Eigen::Vector4d Seesaw::free_rates(const Eigen::Vector4d& x, double u) const {
    const SeesawParams& p = p_;
    const Coefficients& k = k_;
    const double xc = x(0), xd = x(2), thd = x(3);
    const double s = std::sin(x(1)), c = std::cos(x(1));
    const double F_c = k.alpha_u * u - k.beta * xd;
    const double M22 = k.M22_0 + p.m_c * xc * xc;
    const double tau1 = F_c - p.B_c * xd + p.m_c * xc * thd * thd - k.m_c_g * s;
    const double tau2 = k.neg_B_sw * thd - k.two_m_c * xc * xd * thd - p.g * c * (p.m_c * xc + k.m_d_x_d) + k.g_H * s;
    const double det = p.m_c * M22 - k.M12_sq;
    Eigen::Vector4d dx;
    dx << x(2), x(3), (M22 * tau1 - k.M12 * tau2) / det, (p.m_c * tau2 - k.M12 * tau1) / det;
    return dx;
}

std::vector<std::string> Seesaw::state_names() const { return {"x_c", "theta", "x_c_dot", "theta_dot"}; }
std::vector<std::string> Seesaw::state_units() const { return {"m", "rad", "m/s", "rad/s"}; }

Eigen::VectorXd Seesaw::derivatives(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const {
    plant_support::check_sizes(x, u);
    return rates(x, u);
}

// The integrators' path: sizes only (a wrong size would read out of bounds); the values are
// the integrator's own and their finiteness is the run's result, checked where it is reported.
void Seesaw::derivatives_into(const Eigen::VectorXd& x, const Eigen::VectorXd& u, Eigen::VectorXd& dx) const {
    if (x.size() != 4 || u.size() != 1) plant_support::check_sizes(x, u);
    dx = rates(x, u);
}

Eigen::Vector4d Seesaw::rates(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const {
    const Eigen::Vector4d xs = x;
    Eigen::Vector4d dx = free_rates(xs, u(0));
    // A contact holds while the state is on it, not moving away, and the free acceleration
    // points into it; that is the sign condition on the constraint force (lambda =
    // -(det/m_c) theta_ddot_free for the ground, -(det/M22) x_c_ddot_free for a stop).
    // kOn absorbs the rounding of a clamped coordinate.
    constexpr double kOn = 1e-12;
    const double sth = sign_of(x(1)), sx = sign_of(x(0));
    const bool ground = std::abs(x(1)) >= p_.theta_lim - kOn && sth * x(3) <= kOn && sth * dx(3) > 0.0;
    const bool stop = std::abs(x(0)) >= p_.x_lim - kOn && sx * x(2) <= kOn && sx * dx(2) > 0.0;
    if (!ground && !stop) return dx;
    if (ground && stop) return Eigen::Vector4d::Zero();

    const Free<double> f = free_model<double>(p_, x(0), x(1), x(2), x(3), u(0));
    if (ground) {
        // Arm held: the cart runs on the fixed incline, m_c x_c_ddot = tau1. Adding the free
        // model's m_c D_t tau2 / det term instead (a clamp after free motion) would push the
        // cart as if the arm could turn and lifts it off about 0.07 s early (models.md 1.4).
        dx << x(2), 0.0, f.tau1 / f.M11, 0.0;
        // On the reduced motion the cart may now run into a stop.
        if (std::abs(x(0)) >= p_.x_lim - kOn && sx * x(2) <= kOn && sx * dx(2) > 0.0) dx << 0.0, 0.0, 0.0, 0.0;
    } else {
        // Cart held against a stop: the arm turns alone, M22 theta_ddot = tau2.
        dx << 0.0, x(3), 0.0, f.tau2 / f.M22;
        if (std::abs(x(1)) >= p_.theta_lim - kOn && sth * x(3) <= kOn && sth * dx(3) > 0.0) dx << 0.0, 0.0, 0.0, 0.0;
    }
    return dx;
}

StateSpace Seesaw::linearize(const Eigen::VectorXd& x0, const Eigen::VectorXd& u0) const {
    return plant_support::linearize([this](const auto& x, const auto& u) { return free_derivatives<Jet>(p_, x, u); }, x0, u0,
                                    measured_states());
}

double Seesaw::energy(const Eigen::VectorXd& x) const {
    require_shape("x", x, 4, 1);
    const Free<double> f = free_model<double>(p_, x(0), x(1), x(2), x(3), 0.0);
    const double H = p_.m_c * p_.D_t + p_.m_sw * p_.D_c + p_.m_d * p_.D_t;
    const double T = 0.5 * (f.M11 * x(2) * x(2) + 2.0 * f.M12 * x(2) * x(3) + f.M22 * x(3) * x(3));
    const double V = p_.g * (H * std::cos(x(1)) + (p_.m_c * x(0) + p_.m_d * p_.x_d) * std::sin(x(1)));
    return T + V;
}

void Seesaw::enforce_limits(Eigen::VectorXd& x) const {
    // Runs after every integration step: a size test, not the string-building checks.
    if (x.size() != 4) require_shape("x", x, 4, 1);
    // An inelastic impact is an impulse P on the blocked coordinate only, M dq_dot = P e_k,
    // sized so that the blocked velocity becomes 0; the other coordinate keeps its momentum.
    if (std::abs(x(1)) >= p_.theta_lim) {
        const double s = sign_of(x(1));
        x(1) = s * p_.theta_lim;
        if (s * x(3) > 0.0) {
            x(2) -= p_.D_t * x(3);  // m_c dx_c_dot - m_c D_t dtheta_dot = 0
            x(3) = 0.0;
        }
    }
    if (std::abs(x(0)) >= p_.x_lim) {
        const double s = sign_of(x(0));
        x(0) = s * p_.x_lim;
        if (s * x(2) > 0.0) {
            const Free<double> f = free_model<double>(p_, x(0), x(1), x(2), x(3), 0.0);
            x(3) += f.M12 * x(2) / f.M22;  // -m_c D_t dx_c_dot + M22 dtheta_dot = 0, dx_c_dot = -x_c_dot
            x(2) = 0.0;
        }
    }
    // The stop's impulse may have turned the arm into the ground: that impact is inelastic too
    // (the cart is now at rest against its stop, so nothing is passed on).
    if (std::abs(x(1)) >= p_.theta_lim && sign_of(x(1)) * x(3) > 0.0) x(3) = 0.0;
}

Eigen::VectorXd Seesaw::operating_point(const std::string& name) const {
    if (name != "upright")
        throw ValueError("operating_point", "unknown operating point \"" + name + "\" for the seesaw; known: upright");
    Eigen::VectorXd x = Eigen::VectorXd::Zero(4);
    // At theta = 0 the disturbance mass is balanced by the cart: m_c x_c + m_d x_d = 0.
    x(0) = -p_.m_d * p_.x_d / p_.m_c;
    return x;
}

std::vector<PlantParameter> Seesaw::parameters() const { return plant_support::list(kFields, p_); }

void Seesaw::set_parameter(const std::string& name, double value) {
    plant_support::set(kFields, p_, name, value, "seesaw");
    k_ = coefficients(p_);
}

Eigen::VectorXd Seesaw::quantization_steps() const {
    Eigen::VectorXd q = Eigen::VectorXd::Zero(4);
    q(0) = 2.275e-5;  // cart encoder K_ec [m/count] (seed 000 Table 2 prints no unit)
    q(1) = 0.0015;    // tilt encoder K_E_SW [rad/count]
    return q;
}

PlantFacts Seesaw::facts() const {
    PlantFacts f;
    f.swing_up = false;
    f.swing_up_reason = "the seesaw starts on its ground stop and is levelled by the balance controller alone: "
                        "there is nothing to swing up";
    // Seed 000: SFC1's poles (section 5.1) and LQR1's weights (Table 4, R = 10).
    f.default_poles = {{-7, 0}, {-1.7025, 1.1532}, {-1.7025, -1.1532}, {-13.5729, 0}};
    f.default_Q_diag = Eigen::Vector4d(2000, 6000, 0, 0);
    f.default_R = 10.0;
    f.default_observer_poles = {{-40, 0}, {-45, 0}, {-50, 0}, {-55, 0}};
    // Seed 000's Table 6 runs start with the cart at -0.374 m and the seesaw on its stop.
    f.presets = {
        {"seed", "Seed start",
         "Seed 000, Table 6 runs: cart at x_c = -0.374 m, seesaw resting on its stop theta = 0.212232037043 rad "
         "(12.16 deg), at rest",
         Eigen::Vector4d(-0.374, 0.212232037043, 0, 0)},
        {"zero", "Zero", "The upright operating point: every state 0 (nothing to correct)", operating_point("upright")},
    };
    f.checks = {
        {"balance_time", "t_b < 5 s", "balance_time_s", 5.0, "s", "seed 000 specification"},
        {"deviation_index", "I_p < 0.02 rad", "deviation_index", 0.02, "rad", "seed 000 specification"},
        plant_support::stays_balanced_check("theta"),
    };
    f.schematic = "seesaw";
    f.start_ranges = {{0, -p_.x_lim, p_.x_lim, "the cart's travel between its end stops (x_lim)"},
                      {1, -p_.theta_lim, p_.theta_lim, "the seesaw's tilt between its ground stops (theta_lim)"}};
    return f;
}

}  // namespace fulcrum::core
