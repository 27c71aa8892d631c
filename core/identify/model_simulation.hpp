#pragma once
// The model's response to a recorded experiment, by fixed-step RK4:
//   x_{k+1} = RK4^s(x_k; u_k), s substeps of h = (t_{k+1} - t_k) / s, s the least with h <= max_step_s
//   open loop:   u_k = the recorded input
//   closed loop: u_k = sat(u_op - K (x_k - x_op) + e_k)   (angles of wrapped states compared mod 2 pi)
// On two scalars (one template, model_simulation_impl.hpp): double for validation (the plant's
// full model with its constraints and its input path, as the simulator runs it) and Sensitivity
// for estimation (the smooth model of derivatives_sensitive, with derivatives along the
// estimated parameters and start states).
#include <Eigen/Dense>

#include "core/identify/experiment.hpp"
#include "core/plants/plant.hpp"

namespace fulcrum::core {

struct SimulationOptions {
    double max_step_s = 1e-3;  // RK4 step bound [s]; the step divides each sample interval evenly
};

// The substeps for one sample interval dt: ceil(dt / max_step_s), at least 1.
int substeps(double dt_s, const SimulationOptions& options);

struct SimulatedOutputs {
    Eigen::MatrixXd y;          // N x outputs: the model's outputs, wrapped states unwrapped
    Eigen::Index finite = 0;    // rows before the first non-finite state (= N when all are)
};

// Double path (validation). The rows from `finite` on are NaN: the model diverged there.
SimulatedOutputs simulate_outputs(const Plant& plant, const Experiment& e, const LoopModel& loop,
                                  const SimulationOptions& options = {});

// A series of a wrapped angle made continuous: each step's jump reduced mod 2 pi to (-pi, pi]
// (valid while the angle moves less than pi a sample).
void unwrap_in_place(Eigen::Ref<Eigen::VectorXd> angle);

}  // namespace fulcrum::core
