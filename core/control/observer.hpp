#pragma once
// State observers for x' = A x + B u + G w, y = C x + D u + v (w, v white noise with
// E[w w'] = Qn, E[v v'] = Rn, E[w v'] = Nn).
//   Luenberger: x_hat' = A x_hat + B u + L (y - y_hat), L = place(A', C', poles)'.
//   lqe (continuous steady-state Kalman): P solves the dual CARE, L = (P C' + G Nn) Rn^-1.
//   dlqe (discrete steady-state Kalman, two labelled forms):
//     predictor  x_hat[k+1|k] = A x_hat[k|k-1] + B u[k] + L (y[k] - C x_hat[k|k-1]),
//                L = (A P C' + G Nn)(C P C' + Rn)^-1  (P: prior covariance, dual DARE)
//     filter     x_hat[k|k] = x_hat[k|k-1] + M (y[k] - C x_hat[k|k-1]),
//                M = P C' (C P C' + Rn)^-1, posterior covariance Z = P - M C P (Nn = 0).
#include <Eigen/Dense>
#include <complex>
#include <vector>

namespace fulcrum::core {

struct ObserverResult {
    Eigen::MatrixXd L;          // n x p observer gain
    Eigen::VectorXcd poles;     // eig(A - L C)
};
ObserverResult luenberger(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& C,
                          const std::vector<std::complex<double>>& poles);

struct KalmanResult {
    Eigen::MatrixXd L;          // n x p continuous Kalman gain
    Eigen::MatrixXd P;          // steady-state error covariance
    Eigen::VectorXcd poles;     // eig(A - L C)
};
// G may be empty (G = I, noise on every state).
KalmanResult lqe(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& G,
                 const Eigen::Ref<const Eigen::MatrixXd>& C, const Eigen::Ref<const Eigen::MatrixXd>& Qn,
                 const Eigen::Ref<const Eigen::MatrixXd>& Rn, const Eigen::Ref<const Eigen::MatrixXd>& Nn = Eigen::MatrixXd());

struct DiscreteKalmanResult {
    Eigen::MatrixXd L_predictor;  // n x p, predictor form gain
    Eigen::MatrixXd M_filter;     // n x p, filter (innovation) form gain, MATLAB dlqe's M
    Eigen::MatrixXd P_prior;      // n x n, a-priori error covariance
    Eigen::MatrixXd Z_posterior;  // n x n, a-posteriori error covariance
    Eigen::VectorXcd poles;       // eig(A - L_predictor C)
};
DiscreteKalmanResult dlqe(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& G,
                          const Eigen::Ref<const Eigen::MatrixXd>& C, const Eigen::Ref<const Eigen::MatrixXd>& Qn,
                          const Eigen::Ref<const Eigen::MatrixXd>& Rn,
                          const Eigen::Ref<const Eigen::MatrixXd>& Nn = Eigen::MatrixXd());

}  // namespace fulcrum::core
