#pragma once
// Algebraic Riccati equations, stabilizing solution S = S' >= 0.
//   CARE: A'S + S A - (S B + N) R^-1 (B'S + N') + Q = 0,   A - B K stable (Re < 0)
//   DARE: A'S A - S - (A'S B + N)(R + B'S B)^-1 (B'S A + N') + Q = 0,   |eig(A - B K)| < 1
// with the gain K = R^-1 (B'S + N') (CARE) or (R + B'S B)^-1 (B'S A + N') (DARE).
// Methods, in the order tried; the first stabilizing solution whose relative residual is
// below kRiccatiResidualTol is returned, else the best one below 1e-6, else an error:
//   CARE: matrix sign function of the Hamiltonian (Byers 1987, the fast path), ordered real
//         Schur form of the Hamiltonian (Laub 1979), SLICOT SB02OD (Van Dooren 1981).
//   DARE: ordered QZ of the symplectic pencil (Pappas, Laub & Sandell 1980), SB02OD.
#include <Eigen/Dense>
#include <string>

namespace fulcrum::core {

struct RiccatiResult {
    Eigen::MatrixXd S;                  // n x n stabilizing solution
    Eigen::MatrixXd K;                  // m x n optimal gain for u = -K x
    Eigen::VectorXcd closed_loop_poles; // eig(A - B K), sorted as poles() sorts
    double residual = 0.0;              // |Res(S)|_F over the sum of its terms' norms (riccati.cpp)
    std::string method;                 // "sign", "schur", "qz" or "slicot-sb02od"
};

// Relative residual a solve must meet to be returned without trying the next method.
constexpr double kRiccatiResidualTol = 1e-9;

// Throws, each naming its field:
//  DimensionError / NonFiniteError  shapes or NaN/Inf in A, B, Q, R, N
//  WeightError("Q")  Q not symmetric positive semidefinite (or Q - N R^-1 N' not PSD, "N")
//  WeightError("R")  R not symmetric positive definite
//  NotStabilizableError("B")  "(A, B) is not stabilizable: mode at s = 3.14 is uncontrollable ..."
//  NotDetectableError("Q")    "(Q, A) is not detectable: mode at s = ... is unobservable ..."
//  RiccatiError("")  Hamiltonian eigenvalue on the imaginary axis (unit circle for DARE),
//                    or a residual above tolerance after both methods
RiccatiResult care(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                   const Eigen::Ref<const Eigen::MatrixXd>& Q, const Eigen::Ref<const Eigen::MatrixXd>& R,
                   const Eigen::Ref<const Eigen::MatrixXd>& N = Eigen::MatrixXd());
RiccatiResult dare(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                   const Eigen::Ref<const Eigen::MatrixXd>& Q, const Eigen::Ref<const Eigen::MatrixXd>& R,
                   const Eigen::Ref<const Eigen::MatrixXd>& N = Eigen::MatrixXd());

// Relative residuals of a candidate S (used by the solvers and by tests).
double care_residual(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                     const Eigen::Ref<const Eigen::MatrixXd>& Q, const Eigen::Ref<const Eigen::MatrixXd>& R,
                     const Eigen::Ref<const Eigen::MatrixXd>& N, const Eigen::Ref<const Eigen::MatrixXd>& S);
double dare_residual(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                     const Eigen::Ref<const Eigen::MatrixXd>& Q, const Eigen::Ref<const Eigen::MatrixXd>& R,
                     const Eigen::Ref<const Eigen::MatrixXd>& N, const Eigen::Ref<const Eigen::MatrixXd>& S);

// One method only, no fallback (for cross-checks and benchmarks); same checks first.
// care_schur: the ordered Schur route. *_slicot: SLICOT SB02OD, the method of Octave's lqr.
RiccatiResult care_schur(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                         const Eigen::Ref<const Eigen::MatrixXd>& Q, const Eigen::Ref<const Eigen::MatrixXd>& R,
                         const Eigen::Ref<const Eigen::MatrixXd>& N = Eigen::MatrixXd());
RiccatiResult care_slicot(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                          const Eigen::Ref<const Eigen::MatrixXd>& Q, const Eigen::Ref<const Eigen::MatrixXd>& R,
                          const Eigen::Ref<const Eigen::MatrixXd>& N = Eigen::MatrixXd());
RiccatiResult dare_slicot(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                          const Eigen::Ref<const Eigen::MatrixXd>& Q, const Eigen::Ref<const Eigen::MatrixXd>& R,
                          const Eigen::Ref<const Eigen::MatrixXd>& N = Eigen::MatrixXd());

}  // namespace fulcrum::core
