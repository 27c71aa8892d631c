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
#include <atomic>
#include <cstdint>
#include <stdexcept>

#include "core/identify/experiment.hpp"
#include "core/plants/plant.hpp"

namespace fulcrum::core {

// The default of SimulationOptions::max_substeps (the server's max_substeps_per_sample): a
// 10 s gap in the data at the default max_step_s of 1 ms.
constexpr std::int64_t kDefaultMaxSubstepsPerSample = 10'000;

struct SimulationOptions {
    double max_step_s = 1e-3;  // RK4 step bound [s]; the step divides each sample interval evenly
    // The most substeps one sample interval may need: data with a longer gap are refused
    // (check_substeps) rather than integrated for hours.
    std::int64_t max_substeps = kDefaultMaxSubstepsPerSample;
    // When set, read before every substep: once true the simulation ends within one substep
    // (simulate_outputs throws SimulationCancelled; the estimator's residuals fail and its
    // search ends cancelled). Owned by the caller; may be set from another thread.
    const std::atomic<bool>* cancel = nullptr;
};

// A simulation ended by SimulationOptions::cancel (not a core::Error: nothing was wrong with
// the request).
class SimulationCancelled : public std::runtime_error {
public:
    SimulationCancelled() : std::runtime_error("the model simulation was cancelled") {}
};

inline bool cancelled(const SimulationOptions& options) {
    return options.cancel != nullptr && options.cancel->load(std::memory_order_relaxed);
}

// The substeps for one sample interval dt: ceil(dt / max_step_s), at least 1 (an interval
// past check_substeps' bound saturates at it; check first).
int substeps(double dt_s, const SimulationOptions& options);

// Throws ValueError naming "<name>.t" when a sample interval of e needs more than
// options.max_substeps substeps of max_step_s (the message names the rows, the jump, the
// substeps it needs and the limit max_substeps_per_sample).
void check_substeps(const Experiment& e, const SimulationOptions& options);

struct SimulatedOutputs {
    Eigen::MatrixXd y;        // N x outputs: the model's outputs, wrapped states unwrapped
    Eigen::Index finite = 0;  // rows before the first non-finite state (= N when all are)
};

// Double path (validation). The rows from `finite` on are NaN: the model diverged there.
SimulatedOutputs simulate_outputs(const Plant& plant, const Experiment& e, const LoopModel& loop,
                                  const SimulationOptions& options = {});

// A series of a wrapped angle made continuous: each step's jump reduced mod 2 pi to (-pi, pi]
// (valid while the angle moves less than pi a sample).
void unwrap_in_place(Eigen::Ref<Eigen::VectorXd> angle);

}  // namespace fulcrum::core
