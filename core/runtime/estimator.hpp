#pragma once
// State estimators: from the measured states y (the plant's measured_states(), quantized
// and noisy) and the input applied over the last sample, an estimate of the full state.
// All run at the control period Ts [s].
//   finite_difference: velocity = (y[k] - y[k-1]) / Ts               (seed 001, Listing 3.5)
//   high_pass:         velocity = w s / (s + w) applied to y           (seed 003, eq. 33)
//   luenberger:        current observer on the ZOH model at the operating point:
//                      x_bar = Ad x_hat + Bd u_prev,  x_hat = x_bar + M (y - C x_bar),
//                      eig((I - M C) Ad) = the requested z-plane poles
//   kalman:            the same with M = dlqe's filter (innovation) gain
// Model-based estimators work in deviations from the operating point (x_op, u_op).
#include <Eigen/Dense>
#include <complex>
#include <memory>
#include <string>
#include <vector>

#include "core/control/filters.hpp"
#include "core/control/state_space.hpp"

namespace fulcrum::core {

class StateEstimator {
public:
    virtual ~StateEstimator() = default;
    // Start at rest on the measurement y0.
    virtual void reset(const Eigen::VectorXd& y0) = 0;
    // One sample: measurement y[k] and the input applied over [k-1, k); returns x_hat[k].
    virtual const Eigen::VectorXd& update(const Eigen::VectorXd& y, const Eigen::VectorXd& u_prev) = 0;
    virtual std::string kind() const = 0;
};

// Positions from the measurement, velocities by differentiating it. `measured[i]` is the
// state index of y(i); `velocity_of[i]` the state index of its derivative (-1: none).
std::unique_ptr<StateEstimator> make_finite_difference(Eigen::Index n, std::vector<Eigen::Index> measured,
                                                       std::vector<Eigen::Index> velocity_of, double Ts);
std::unique_ptr<StateEstimator> make_high_pass(Eigen::Index n, std::vector<Eigen::Index> measured,
                                               std::vector<Eigen::Index> velocity_of, double Ts, double w_rad_s);
// `model` is the continuous linearization (its C selects the measured states).
std::unique_ptr<StateEstimator> make_luenberger(const StateSpace& model, const Eigen::VectorXd& x_op,
                                                const Eigen::VectorXd& u_op, double Ts,
                                                const std::vector<std::complex<double>>& poles_s);
// Process noise Qn on every state (n x n) and measurement noise Rn (p x p) of the sampled model.
std::unique_ptr<StateEstimator> make_kalman(const StateSpace& model, const Eigen::VectorXd& x_op,
                                            const Eigen::VectorXd& u_op, double Ts, const Eigen::MatrixXd& Qn,
                                            const Eigen::MatrixXd& Rn);

}  // namespace fulcrum::core
