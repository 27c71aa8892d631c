#pragma once
// Linear time-invariant state-space model
//   continuous (Ts == 0):  dx/dt = A x + B u,   y = C x + D u
//   discrete   (Ts  > 0):  x[k+1] = A x[k] + B u[k],   y[k] = C x[k] + D u[k],  t = k Ts [s]
// n states, m inputs, p outputs. Units are the plant's (SI; inputs in volts for Fulcrum's rigs).
#include <Eigen/Dense>

namespace fulcrum::core {

struct StateSpace {
    Eigen::MatrixXd A;  // n x n
    Eigen::MatrixXd B;  // n x m
    Eigen::MatrixXd C;  // p x n
    Eigen::MatrixXd D;  // p x m
    double Ts = 0.0;    // sample time [s]; 0 for a continuous model

    StateSpace() = default;
    // Checks shapes and finiteness; throws DimensionError / NonFiniteError / ValueError
    // naming "A", "B", "C", "D" or "Ts". Empty C means C = I (all states measured);
    // empty D means D = 0 (p x m).
    StateSpace(Eigen::MatrixXd A, Eigen::MatrixXd B, Eigen::MatrixXd C = {},
               Eigen::MatrixXd D = {}, double Ts = 0.0);

    Eigen::Index n() const { return A.rows(); }
    Eigen::Index m() const { return B.cols(); }
    Eigen::Index p() const { return C.rows(); }
    bool is_discrete() const { return Ts > 0.0; }
};

// Validates (A, B) for the design functions that take bare matrices: A square and
// non-empty, B with A's row count and at least one column, all finite.
void check_ab(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B);
// check_ab, and a finite gain K of u = -K x: inputs x states (DimensionError "K").
void check_abk(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
               const Eigen::Ref<const Eigen::MatrixXd>& K);

}  // namespace fulcrum::core
