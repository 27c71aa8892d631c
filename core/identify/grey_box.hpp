#pragma once
// Grey-box estimation of named plant parameters from recorded experiments (seed 003 sections 4
// and 6; MATLAB's nlgreyest), by Ceres Solver's bounded trust-region least squares:
//   minimise  1/2 sum_e sum_k sum_j (w_j r_{e,k,j})^2,  r = y_hat(t_k; theta, x0) - y_k
// (an angle of a wrapped state compared mod 2 pi), y_hat from the model simulation of
// model_simulation.hpp on the Sensitivity scalar: the Jacobian is exact (forward-mode automatic
// differentiation through the fixed-step RK4), not a finite difference.
//   Log form: a parameter with a positive initial guess and no negative lower bound is estimated as
//   z = ln theta (positive by construction, relative steps); its standard error is
//   theta * se(z) (first order).
//   Multiple shooting (segment_s > 0): each experiment is cut into segments with a start state
//   of their own (estimated with the parameters), so an open-loop simulation of an unstable
//   plant stays within a segment's growth; the first segment's start is estimated or fixed.
//   Covariance (ceres::Covariance): cov = sigma^2 (J'J)^-1 with sigma^2 = SSR / (N - p), N
//   residuals, p unknowns (parameters and estimated start states).
//   Identifiability: the parameters' information with the start states eliminated,
//   M = sum_s (Jt' Jt - Jt' Jx (Jx' Jx)^-1 Jx' Jt), scaled to unit diagonal; a parameter the
//   outputs do not depend on, or a smallest eigenvalue below 1e-10 of the largest, is reported
//   as not identifiable with the parameters of that eigenvector (those that trade off).
#include <Eigen/Dense>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "core/identify/experiment.hpp"
#include "core/identify/model_simulation.hpp"
#include "core/plants/plant.hpp"

namespace fulcrum::core {

struct ParameterGuess {
    std::string name;  // a name of plant.parameters()
    double initial = 0.0;
    double min = -std::numeric_limits<double>::infinity();  // bounds, in the parameter's unit
    double max = std::numeric_limits<double>::infinity();
    // Parameters that take this one's value (a DC motor's torque constant k_t and back-EMF
    // constant k_m are one number in SI units; the model keeps both because the rigs' files do).
    std::vector<std::string> tied;
};

struct GreyBoxIteration {
    int iteration = 0;
    double cost = 0.0;           // 1/2 SSR (weighted)
    double gradient_norm = 0.0;  // max norm
    double step_norm = 0.0;
};

struct GreyBoxOptions {
    SimulationOptions simulation;
    double segment_s = 0.0;         // multiple shooting segment length [s]; 0: one per experiment
    bool estimate_x0 = true;        // estimate each experiment's start state (else Experiment::x0 is fixed)
    Eigen::VectorXd state_weights;  // w for each state's output (n entries; empty: all 1)
    int max_iterations = 100;
    double function_tolerance = 1e-10;  // relative cost change that ends the search
    double parameter_tolerance = 1e-10;
    // Called after every iteration; returning false cancels the search (the result so far,
    // with cancelled = true). simulation.cancel stops it sooner, inside a model evaluation:
    // then the result holds the parameters so far and no statistics (cancelled = true).
    std::function<bool(const GreyBoxIteration&)> on_iteration;
};

struct EstimatedParameter {
    std::string name, unit;
    std::vector<std::string> tied;  // set to the same value
    double initial = 0.0, value = 0.0, min = 0.0, max = 0.0;
    bool log = false;                 // estimated as ln(theta)
    std::string at_bound;             // "", "min" or "max" (its standard error means nothing)
    std::optional<double> std_error;  // in the parameter's unit; unset at a bound or when not identifiable
};

struct GreyBoxResult {
    std::vector<EstimatedParameter> parameters;
    Eigen::MatrixXd correlation;  // p x p, NaN where undefined
    std::vector<double> cost;     // 1/2 SSR before the first and after every iteration
    int iterations = 0;
    bool converged = false, cancelled = false;
    std::string termination;  // Ceres' reason, one line
    bool identifiable = true;
    std::string not_identifiable;       // why, naming the parameters, when !identifiable
    std::vector<std::string> warnings;  // strong correlations, parameters at bounds, ...
    double ssr = 0.0;                   // weighted sum of squared residuals at the estimate
    Eigen::Index residuals = 0, unknowns = 0;
    double sigma = 0.0;                 // sqrt(SSR / (N - p)), the residuals' standard deviation
    double reciprocal_condition = 0.0;  // of the scaled parameter information M
    std::vector<Eigen::VectorXd> x0;    // each experiment's start state at the estimate
};

// Throws ValueError naming "estimate.<name>" (unknown name, a guess outside its bounds, min >= max,
// a value the plant refuses, a tie to an unknown or estimated parameter), "plant" (no sensitivity model),
// "<experiment>.<field>" (check_experiment), "<experiment>.t" (a gap past simulation.max_substeps, check_substeps),
// "estimate" (more unknown directions than kMaxSensitivities, nothing to estimate), "segment_s" (negative, or shorter
// than 2 samples). The checks estimate_grey_box makes of the guesses, alone (before a job is queued): names, bounds,
// the guess inside them, ties. Throws as estimate_grey_box.
void check_guesses(const Plant& plant, const std::vector<ParameterGuess>& guesses);

GreyBoxResult estimate_grey_box(const Plant& plant, const std::vector<Experiment>& experiments, const LoopModel& loop,
                                const std::vector<ParameterGuess>& guesses, const GreyBoxOptions& options = {});

}  // namespace fulcrum::core
