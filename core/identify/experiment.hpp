#pragma once
// One recorded experiment as identification sees it, and the loop it was recorded in.
//   t_k [s], k = 0 .. N-1, strictly increasing; the input u_k [V] is held over [t_k, t_k+1)
//   (the zero-order hold of the sampled loop); y_k: the measured outputs, one column per
//   output state (state units).
// Open loop: the model is driven by the recorded u. Closed loop (seed 003 section 6, seed 000's
// validation): the model runs its own loop, u = sat(u_op - K (x - x_op) + e_k), with e the
// recorded excitation added to the feedback (0 without one), so an unstable plant stays bounded.
// Held rows (held[k]: the rig did not measure sample k, a sample lost on its line, y_k repeats
// the one before): the model runs through them with the recorded input, but they are left out
// of every comparison with y (residuals, their count, MSE and fits, the start state's).
#include <Eigen/Dense>
#include <limits>
#include <string>
#include <vector>

namespace fulcrum::core {

struct Experiment {
    std::string name;                   // names it in messages ("run 12", "qube.csv")
    Eigen::VectorXd t;                  // sample times [s]
    Eigen::VectorXd u;                  // applied input [V]; open loop (N entries)
    Eigen::VectorXd excitation;         // closed loop: added to the feedback's command [V]; empty: none
    std::vector<Eigen::Index> outputs;  // the state each column of y measures
    Eigen::MatrixXd y;                  // N x outputs.size()
    Eigen::VectorXd x0;                 // the start state (n entries): given, or the estimate's start
    std::vector<bool> held;             // N entries, true: row k not measured; empty: every row measured

    bool measured(Eigen::Index k) const {
        return held.empty() || static_cast<std::size_t>(k) >= held.size() || !held[static_cast<std::size_t>(k)];
    }
    Eigen::Index measured_rows() const;  // rows with a measurement (N without held rows)
};

struct LoopModel {
    bool closed = false;
    Eigen::MatrixXd K;           // 1 x n, u = -K x (seed convention)
    Eigen::VectorXd x_op, u_op;  // the operating point the gain acts about (zero: empty)
    double u_limit_v = std::numeric_limits<double>::infinity();  // |u| limit [V]
};

class Plant;

// A start state read from the data at sample k: each measured state its output's value; a
// state named "<output>_dot" (the team's naming: arm_dot, theta_dot) the output's rate at
// sample k, the linear term of a least-squares quadratic over the next 20 samples; every
// other state 0. Held rows are left out: at a held sample k the value is the quadratic's at
// t_k (its constant term), or the nearest measured sample's when fewer than 2 are in reach.
Eigen::VectorXd start_state_from_data(const Plant& plant, const Experiment& e, Eigen::Index k = 0);

// Throws ValueError / NonFiniteError / DimensionError naming "<name>.t", "<name>.u",
// "<name>.y", "<name>.outputs", "<name>.x0", "loop.K", ... : sizes agree, t strictly increasing,
// every value finite, at least 2 samples, outputs are distinct states of an n-state plant;
// held empty or N entries, and at least 2 rows measured ("<name>.held").
void check_experiment(const Experiment& e, Eigen::Index n, const LoopModel& loop);

}  // namespace fulcrum::core
