#pragma once
// The one template behind simulate_outputs (double) and the estimator's residuals
// (Sensitivity): internal to core/identify.
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <vector>

#include "core/identify/model_simulation.hpp"

namespace fulcrum::core::identify_detail {

inline double value_of(double v) { return v; }
inline double value_of(const Sensitivity& v) { return v.value(); }

// sat(v) to +-limit; a saturated command carries no derivative (it is the constant limit).
template <class S>
S saturate(const S& v, double limit) {
    if (value_of(v) > limit) return S(limit);
    if (value_of(v) < -limit) return S(-limit);
    return v;
}

// The model's right-hand side on scalar S: Sensitivity -> derivatives_sensitive with theta;
// double -> the plant's own derivatives_into (constraints included).
struct DoubleRhs {
    const Plant& plant;
    mutable Eigen::VectorXd xv, uv, dxv;
    explicit DoubleRhs(const Plant& p) : plant(p), xv(p.n()), uv(1), dxv(p.n()) {}
    void operator()(const double* x, double u, double* dx) const {
        for (Eigen::Index i = 0; i < xv.size(); ++i) xv(i) = x[i];
        uv(0) = u;
        plant.derivatives_into(xv, uv, dxv);
        for (Eigen::Index i = 0; i < xv.size(); ++i) dx[i] = dxv(i);
    }
    // After each step, as the simulator does: contacts, wrapping.
    void after_step(double* x) const {
        for (Eigen::Index i = 0; i < xv.size(); ++i) xv(i) = x[i];
        plant.enforce_limits(xv);
        for (Eigen::Index i = 0; i < xv.size(); ++i) x[i] = xv(i);
    }
    double actuate(double u) const {
        if (!plant.has_input_path()) return u;
        uv(0) = u;
        plant.actuate_in_place(uv);
        return uv(0);
    }
};

struct SensitivityRhs {
    const Plant& plant;
    const Sensitivity* theta;
    void operator()(const Sensitivity* x, const Sensitivity& u, Sensitivity* dx) const {
        plant.derivatives_sensitive(x, u, theta, dx);
    }
    void after_step(Sensitivity*) const {}  // smooth model: no contacts; angles left unwrapped
    Sensitivity actuate(const Sensitivity& u) const { return u; }
};

// Simulates samples k0 .. k1 (inclusive) of e from x (the state at t_k0), calling
// visit(k, x) at each sample before stepping on. Returns false at the first non-finite state,
// and within one substep of opt.cancel being set (the caller tells the two apart by the flag).
template <class S, class Rhs, class Visit>
bool simulate(const Rhs& rhs, const Plant& plant, const Experiment& e, const LoopModel& loop,
              const SimulationOptions& opt, Eigen::Index k0, Eigen::Index k1, std::vector<S>& x, Visit&& visit) {
    const std::size_t n = x.size();
    std::vector<S> k1v(n), k2v(n), k3v(n), k4v(n), tmp(n);
    std::vector<bool> wrapped(n, false);
    for (Eigen::Index w : plant.facts().wrapped_states) wrapped[static_cast<std::size_t>(w)] = true;
    for (Eigen::Index k = k0; k <= k1; ++k) {
        for (std::size_t i = 0; i < n; ++i)
            if (!std::isfinite(value_of(x[i]))) return false;
        visit(k, x);
        if (k == k1) break;
        S u;
        if (loop.closed) {
            S fb = S(loop.u_op.size() ? loop.u_op(0) : 0.0);
            for (std::size_t i = 0; i < n; ++i) {
                S err = x[i] - (loop.x_op.size() ? loop.x_op(static_cast<Eigen::Index>(i)) : 0.0);
                if (wrapped[i]) err = err + (wrap_pi(value_of(err)) - value_of(err));  // mod 2 pi, slope 1
                fb = fb - loop.K(0, static_cast<Eigen::Index>(i)) * err;
            }
            if (e.excitation.size()) fb = fb + e.excitation(k);
            u = saturate(fb, loop.u_limit_v);
        } else {
            u = S(e.u(k));
        }
        u = rhs.actuate(u);
        const double dt = e.t(k + 1) - e.t(k);
        const int s = substeps(dt, opt);
        const double h = dt / s;
        for (int j = 0; j < s; ++j) {
            if (cancelled(opt)) return false;
            rhs(x.data(), u, k1v.data());
            for (std::size_t i = 0; i < n; ++i) tmp[i] = x[i] + (0.5 * h) * k1v[i];
            rhs(tmp.data(), u, k2v.data());
            for (std::size_t i = 0; i < n; ++i) tmp[i] = x[i] + (0.5 * h) * k2v[i];
            rhs(tmp.data(), u, k3v.data());
            for (std::size_t i = 0; i < n; ++i) tmp[i] = x[i] + h * k3v[i];
            rhs(tmp.data(), u, k4v.data());
            for (std::size_t i = 0; i < n; ++i)
                x[i] = x[i] + (h / 6.0) * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i]);
            rhs.after_step(x.data());
        }
    }
    return true;
}

}  // namespace fulcrum::core::identify_detail
