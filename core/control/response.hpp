#pragma once
// Time responses of LTI models.
//   continuous: exact ZOH stepping between samples, x[k+1] = Ad x[k] + Bd u[k] with
//               (Ad, Bd) = c2d(model, dt, zoh): exact for inputs held constant over each step.
//   discrete:   the model's own recursion at its Ts.
// Sample k is at t[k] = k dt. Rows of x, y, u are samples; columns are states/outputs/inputs.
#include <Eigen/Dense>

#include "core/control/state_space.hpp"

namespace fulcrum::core {

struct Response {
    Eigen::VectorXd t;  // N sample times [s]
    Eigen::MatrixXd x;  // N x n states
    Eigen::MatrixXd y;  // N x p outputs, y = C x + D u
    Eigen::MatrixXd u;  // N x m inputs
};

// Free response from x0 over [0, t_final]. dt: step for a continuous model (required > 0);
// ignored (the model's Ts) for a discrete one. N = floor(t_final/dt + 1e-9) + 1 samples at
// t = k dt. Throws DimensionError("x0"), ValueError("dt") unless dt > 0 (continuous),
// ValueError("t_final") unless 0 <= t_final < inf (and at most 1e7 samples).
Response initial(const StateSpace& model, const Eigen::Ref<const Eigen::VectorXd>& x0, double t_final,
                 double dt = 0.0);

// Unit step on input `input` (0-based) from x = 0. ValueError("input") when out of range;
// dt, t_final and the sample count as for initial.
Response step(const StateSpace& model, double t_final, double dt = 0.0, Eigen::Index input = 0);

// Response to sampled inputs u (N x m) at uniformly spaced times t (N, t[0] may be nonzero),
// held constant between samples. For a discrete model t must step by its Ts.
// Throws DimensionError("u"/"x0"), ValueError("t") when t is not uniform and increasing
// (each step within 1e-9 relative of the mean step) or, for a discrete model, its step is not
// Ts; DimensionError("t") when t is empty; NonFiniteError("t"/"u"/"x0").
Response lsim(const StateSpace& model, const Eigen::Ref<const Eigen::MatrixXd>& u,
              const Eigen::Ref<const Eigen::VectorXd>& t, const Eigen::Ref<const Eigen::VectorXd>& x0);

}  // namespace fulcrum::core
