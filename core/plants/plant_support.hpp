#pragma once
// What the plant classes share: the parameter table (name, member, unit, description,
// domain) behind parameters()/set_parameter(), the input-size check, and linearization by
// forward-mode automatic differentiation of a 4-state, 1-input model. Internal to core/.
#include <Eigen/Dense>
#include <string>
#include <utility>
#include <unsupported/Eigen/AutoDiff>
#include <vector>

#include "core/control/errors.hpp"
#include "core/plants/plant.hpp"
#include "core/control/state_space.hpp"

namespace fulcrum::core::plant_support {

// Positive: > 0; NonNegative: >= 0; NonPositive: <= 0; Finite: any; Fraction: (0, 1];
// Angle: (0, pi/2) rad; Duty: whole counts 0..255; Flag: 0 or 1.
enum class Domain { Positive, NonNegative, NonPositive, Finite, Fraction, Angle, Duty, Flag };

template <class P>
struct Field {
    const char* name;
    double P::*member;
    const char* unit;
    const char* description;
    Domain domain;
};

// ValueError("params.<name>") unless v is finite and in the domain.
void check_value(const char* name, Domain domain, double v);

template <class P, std::size_t N>
void check_all(const Field<P> (&fields)[N], const P& p) {
    for (const auto& f : fields) check_value(f.name, f.domain, p.*f.member);
}

template <class P, std::size_t N>
std::vector<PlantParameter> list(const Field<P> (&fields)[N], const P& p) {
    std::vector<PlantParameter> out;
    for (const auto& f : fields) out.push_back({f.name, p.*f.member, f.unit, f.description});
    return out;
}

// Sets the named parameter after checking it; an unknown name lists the known ones.
template <class P, std::size_t N>
void set(const Field<P> (&fields)[N], P& p, const std::string& name, double value, const std::string& plant) {
    std::string known;
    for (const auto& f : fields) {
        if (name == f.name) {
            check_value(f.name, f.domain, value);
            p.*f.member = value;
            return;
        }
        known += (known.empty() ? "" : ", ") + std::string(f.name);
    }
    throw ValueError("params." + name, "unknown " + plant + " parameter \"" + name + "\"; known: " + known);
}

// derivatives_sensitive of a 4-state, 1-input plant whose dynamics<S>(params, x, u) is a
// template: the parameters aggregate P built from theta in its fields' order (N of them,
// parameters() order), then dx = dynamics(P, x, u).
template <class P, std::size_t N, class Dynamics, std::size_t... I>
void sensitive_rates_impl(const Sensitivity* x, const Sensitivity& u, const Sensitivity* theta, Sensitivity* dx,
                          Dynamics&& dynamics, std::index_sequence<I...>) {
    const P p{theta[I]...};
    const Eigen::Matrix<Sensitivity, 4, 1> xs(x[0], x[1], x[2], x[3]);
    const Eigen::Matrix<Sensitivity, 4, 1> d = dynamics(p, xs, u);
    for (int i = 0; i < 4; ++i) dx[i] = d(i);
}
template <class P, std::size_t N, class Dynamics>
void sensitive_rates(const Sensitivity* x, const Sensitivity& u, const Sensitivity* theta, Sensitivity* dx, Dynamics&& dynamics) {
    sensitive_rates_impl<P, N>(x, u, theta, dx, dynamics, std::make_index_sequence<N>{});
}

// x has 4 finite entries and u 1, else DimensionError / NonFiniteError naming "x" or "u".
void check_sizes(const Eigen::VectorXd& x, const Eigen::VectorXd& u);

// The rotary pendulums' operating points: "upright" = 0, "downright" = pendulum at pi, at
// rest; ValueError("operating_point") naming `plant` otherwise.
Eigen::VectorXd rotary_operating_point(const std::string& name, const std::string& plant);

// The check every rig's run is judged by beside its own: the balanced signal stays in the
// t_b band after t_b, out of it kStaysBalancedAllowanceS at most in all and in it at the end
// (metric "stays_balanced", requests/checks_json.hpp).
inline constexpr double kStaysBalancedAllowanceS = 0.5;
SuccessCheck stays_balanced_check(const std::string& signal);

// What the two rotary pendulums share: the pendulum angle wrapped, catch-range switching
// (20 deg offered with swing-up), the stays-balanced check on the pendulum, and the presets "tilt" (0.1 rad from upright: the default, a balance
// controller takes it), "down" (hanging, operating point "downright": needs swing-up) and
// "zero". The caller adds its poles, weights and swing-up support.
PlantFacts rotary_facts(const Plant& plant);

using Jet = Eigen::AutoDiffScalar<Eigen::Matrix<double, 5, 1>>;  // d/d[x; u]

// (A, B) of dx = f(x, u) at (x0, u0), exact to rounding; C picks `measured` states, D = 0.
template <class F>
StateSpace linearize(F&& f, const Eigen::VectorXd& x0, const Eigen::VectorXd& u0,
                     const std::vector<Eigen::Index>& measured) {
    check_sizes(x0, u0);
    Eigen::Matrix<Jet, 4, 1> x;
    for (int i = 0; i < 4; ++i) x(i) = Jet(x0(i), 5, i);
    const Jet u(u0(0), 5, 4);
    const Eigen::Matrix<Jet, 4, 1> dx = f(x, u);
    Eigen::MatrixXd A(4, 4), B(4, 1);
    for (int i = 0; i < 4; ++i) {
        A.row(i) = dx(i).derivatives().template head<4>().transpose();
        B(i, 0) = dx(i).derivatives()(4);
    }
    Eigen::MatrixXd C = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(measured.size()), 4);
    for (std::size_t k = 0; k < measured.size(); ++k) C(static_cast<Eigen::Index>(k), measured[k]) = 1.0;
    return StateSpace(A, B, C, Eigen::MatrixXd::Zero(C.rows(), 1));
}

}  // namespace fulcrum::core::plant_support
