#pragma once
// Structural analysis of (A, B, C): poles, controllability and observability.
//   ctrb(A, B) = [B, AB, ..., A^(n-1) B]          (n x nm)
//   obsv(A, C) = [C; CA; ...; C A^(n-1)]           (np x n)
// PBH test: the mode s of A is uncontrollable iff rank [A - sI, B] < n, unobservable iff
// rank [A - sI; C] < n. Stabilizable: every uncontrollable mode is stable (Re s < 0, or
// |s| < 1 when discrete); detectable likewise for unobservable modes.
#include <Eigen/Dense>
#include <complex>
#include <optional>
#include <string>
#include <vector>

namespace fulcrum::core {

// Eigenvalues of A, sorted by real part then imaginary part (ascending).
Eigen::VectorXcd poles(const Eigen::Ref<const Eigen::MatrixXd>& A);

Eigen::MatrixXd ctrb(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B);
Eigen::MatrixXd obsv(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& C);

// Numerical rank: singular values above tol. tol < 0 means max(rows, cols) * eps * sigma_max
// (MATLAB's rank default).
Eigen::Index rank(const Eigen::Ref<const Eigen::MatrixXd>& M, double tol = -1.0);

// PBH-based (robust for larger n, unlike rank(ctrb)).
bool is_controllable(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B);
bool is_observable(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& C);

// Modes of A that fail the PBH test against B (uncontrollable) or C (unobservable).
std::vector<std::complex<double>> uncontrollable_modes(const Eigen::Ref<const Eigen::MatrixXd>& A,
                                                       const Eigen::Ref<const Eigen::MatrixXd>& B);
std::vector<std::complex<double>> unobservable_modes(const Eigen::Ref<const Eigen::MatrixXd>& A,
                                                     const Eigen::Ref<const Eigen::MatrixXd>& C);

// True when s is a stable pole: Re s < 0 (continuous) or |s| < 1 (discrete).
bool is_stable_pole(std::complex<double> s, bool discrete);

bool is_stabilizable(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                     bool discrete = false);
bool is_detectable(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& C,
                   bool discrete = false);

// Throw NotStabilizableError / NotDetectableError naming the offending mode, e.g.
// "(A, B) is not stabilizable: mode at s = 3.14 is uncontrollable". `pair` is how the
// message names the pair ("(A, B)", "(Q, A)"), `field` the input to blame. `eigenvalues`,
// when given, is eig(A) as poles() returns it, so a caller testing two pairs on the same A
// pays for one eigenvalue solve.
void require_stabilizable(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                          bool discrete, const std::string& pair = "(A, B)", const std::string& field = "B",
                          const Eigen::VectorXcd* eigenvalues = nullptr);
// With boundary_ok, unobservable modes on the stability boundary (Re s = 0, |z| = 1) pass:
// the Riccati solvers report those as a Hamiltonian eigenvalue on the imaginary axis.
void require_detectable(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& C,
                        bool discrete, const std::string& pair = "(C, A)", const std::string& field = "C",
                        bool boundary_ok = false, const Eigen::VectorXcd* eigenvalues = nullptr);
// Throws NotControllableError naming the first uncontrollable mode.
void require_controllable(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                          const std::string& field = "B");

}  // namespace fulcrum::core
