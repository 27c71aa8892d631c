#pragma once
// Model validation (seed 000's MSE, seed 003 eq. 21's FitPercent, MATLAB's compare): the
// model's response to a recorded experiment against its measured outputs, per output.
//   MSE = (1/N) sum (y - y_hat)^2                                     [state unit^2]
//   fit_percent  = 100 (1 - ||y - y_hat|| / ||y - mean(y)||)           (MATLAB's NRMSE)
//   fit_percent_seed003 = 100 (1 - rms(y - y_hat) / |mean(y)|)         (seed 003 as printed)
// Angles of wrapped states are compared as continuous (unwrapped) series.
#include <Eigen/Dense>
#include <string>
#include <vector>

#include "core/identify/experiment.hpp"
#include "core/identify/model_simulation.hpp"
#include "core/metrics/metrics.hpp"
#include "core/plants/plant.hpp"

namespace fulcrum::core {

struct OutputFit {
    std::string output;           // the state's name
    std::string unit;
    double mse = 0.0;             // [unit^2]
    Metric fit_percent;           // MATLAB's normalization
    Metric fit_percent_seed003;   // seed 003 eq. (21)'s
};

struct Validation {
    std::vector<OutputFit> outputs;
    Eigen::MatrixXd measured;     // N x outputs, wrapped states unwrapped
    Eigen::MatrixXd simulated;    // the model's, on the same branch as measured
    bool diverged = false;        // the model went non-finite (fits over the finite part)
    double diverged_at_s = 0.0;
};

// The double path of model_simulation (the plant's full model and input path). Throws as
// check_experiment.
Validation validate_model(const Plant& plant, const Experiment& e, const LoopModel& loop,
                          const SimulationOptions& options = {});

// The start state that best explains the measured outputs of e (MATLAB compare's estimated
// initial condition): min over x0 of sum_k ||y_k - y_hat_k(x0)||^2 over the samples within
// window_s of the start (0: all of them), by Levenberg-Marquardt on forward differences of the
// double path; it starts from e.x0 (start_state_from_data's, typically). For a validation run,
// so that a start read from noisy data does not count against the model. Parameters stay as
// the plant has them. Throws as check_experiment; ValueError("x0") when the model diverges
// from e.x0 within the window.
struct StartStateFit {
    Eigen::VectorXd x0;
    int iterations = 0;
    double cost_start = 0.0, cost = 0.0;  // sums of squared output errors over the window
};
StartStateFit estimate_start_state(const Plant& plant, const Experiment& e, const LoopModel& loop,
                                   const SimulationOptions& options = {}, double window_s = 0.0);

}  // namespace fulcrum::core
