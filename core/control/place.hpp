#pragma once
// Pole placement by state feedback: find K (m x n) so that eig(A - B K) = poles.
//   m = 1: K is unique; computed by a numerically sound method (not Ackermann's formula).
//   m > 1: the freedom left is used to make the closed-loop eigenvectors well conditioned
//          (robust assignment, Kautsky-Nichols-Van Dooren 1985 / Tits-Yang 1996).
// Works the same for continuous and discrete models (poles in s or z).
//
// Only the column space of B matters: with the SVD B = [U0 U1] [Z; 0] (Z is r x m,
// r = rank(B)) the design is done for U0 and K = Z^+ k, the minimum-norm gain (rows of K
// orthogonal to null(B)). So m means rank(B) below, and rank(B) < m is allowed.
//
// r = 1, Schur method (Varga 1981): with A - B K = Q T Q^H (complex Schur form, T upper
//   triangular), each step sets the last diagonal entry of T to the next pole by a feedback
//   acting on the last column only, then rotates it to the top of the unassigned block.
//   method = "single-input".
// r > 1, eigenvector method (KNV 1985 "method 0", Tits-Yang 1996):
//   (A - B K) X = X Lambda,   X = closed-loop eigenvectors (unit columns), Lambda = diag(poles)
//   x_j in S_j = null(U1' (A - lambda_j I))      (dim S_j = r when (A, B) is controllable)
//   K = Z^+ U0' (A - X Lambda X^-1)
//   The x_j are chosen, one column (or conjugate pair) at a time, to maximise |det X| with
//   unit columns, which keeps cond(X), and with it the sensitivity of the closed-loop poles
//   to perturbations of A - B K, small. Complex pairs are handled in real arithmetic:
//   columns [Re x, Im x] and 2x2 blocks [a b; -b a] in Lambda for the pair a +- b i.
//   method = "knv0"; iterations = number of sweeps.
//
// Pole-set tolerance: two poles closer than 1e-8 * max(1, |p|) count as the same pole
// (for the repeat count and for pairing conjugates), and a pole with |Im p| below that is
// taken as real. Conjugate partners are averaged, so the set used is exactly self-conjugate.
#include <Eigen/Dense>
#include <complex>
#include <string>
#include <vector>

namespace fulcrum::core {

struct PlaceResult {
    Eigen::MatrixXd K;             // m x n, for u = -K x
    Eigen::VectorXcd requested;    // the poles asked for, sorted as poles() sorts
    Eigen::VectorXcd achieved;     // eig(A - B K), sorted and matched to `requested`
    double max_abs_error = 0.0;    // max |achieved_i - requested_i|
    double max_rel_error = 0.0;    // max |achieved_i - requested_i| / max(1, |requested_i|)
    std::string method;            // algorithm used, e.g. "knv0", "single-input"
    int iterations = 0;            // robust-assignment sweeps (0 for single input)
    // 2-norm condition number of the designed complex eigenvector matrix X (unit columns):
    // the closed-loop poles move by about eigvec_cond * |dA| under a perturbation dA of A - B K.
    double eigvec_cond = 0.0;
    // The same for the starting X, before the robust sweeps. eigvec_cond <= initial_eigvec_cond
    // (the best iterate is kept); the two are equal when r = 1, where X is unique.
    double initial_eigvec_cond = 0.0;
};

// Throws:
//  DimensionError / NonFiniteError  bad A or B (field "A", "B"), non-finite pole ("poles")
//  PoleError("poles")  empty list, count != n, set not closed under conjugation, a pole
//                      repeated more than rank(B) times; also when the eigenvector matrix is
//                      numerically singular (poles too close together for this B)
//  NotControllableError("B")  (A, B) not controllable (names the uncontrollable mode)
// A small mismatch between achieved and requested poles is not an error: it is reported in
// max_abs_error / max_rel_error.
PlaceResult place(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                  const std::vector<std::complex<double>>& poles);

}  // namespace fulcrum::core
