#include "core/control/riccati.hpp"

#include <algorithm>
#include <optional>
#include <cmath>
#include <sstream>
#include <vector>

#include "core/control/analysis.hpp"
#include "core/control/checks.hpp"
#include "core/control/errors.hpp"
#include "core/control/lapack.hpp"
#include "core/control/state_space.hpp"

namespace fulcrum::core {

namespace {

// A solve whose relative residual is above the target is repeated with SLICOT; above the
// limit it is an error. Between the two the answer is returned with its residual: the
// problem is then ill conditioned, and the caller sees how far it is from exact.
constexpr double kResidualLimit = 1e-6;

// The weights after the cross term is folded in (Anderson & Moore, "Optimal Control", 2.4):
// with u = v - R^-1 N' x the cost has no cross term, the plant becomes A - B R^-1 N' and the
// state weight Q - N R^-1 N'. Both solvers and the checks work on this form.
struct Problem {
    Eigen::MatrixXd A, B, Q, R, N;
    Eigen::MatrixXd Ar, Qr, G;  // reduced A, reduced Q, G = B R^-1 B'
    bool discrete = false;
};

Problem check_and_reduce(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                         const Eigen::Ref<const Eigen::MatrixXd>& Q, const Eigen::Ref<const Eigen::MatrixXd>& R,
                         const Eigen::Ref<const Eigen::MatrixXd>& N, bool discrete) {
    check_ab(A, B);
    const Eigen::Index n = A.rows(), m = B.cols();
    require_shape("Q", Q, n, n);
    require_psd("Q", Q);
    require_shape("R", R, m, m);
    require_pd("R", R);
    Problem p;
    p.A = A;
    p.B = B;
    p.Q = symmetric_part(Q);
    p.R = symmetric_part(R);
    p.discrete = discrete;
    if (N.size() == 0) {
        p.N = Eigen::MatrixXd::Zero(n, m);
    } else {
        require_shape("N", N, n, m);
        require_finite("N", N);
        p.N = N;
    }
    const Eigen::LLT<Eigen::MatrixXd> Rllt(p.R);
    const Eigen::MatrixXd RinvNt = Rllt.solve(p.N.transpose());  // m x n
    p.Ar = p.A - p.B * RinvNt;
    p.Qr = p.Q - p.N * RinvNt;
    p.Qr = symmetric_part(p.Qr);
    if (N.size() != 0) {
        Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(p.Qr, Eigen::EigenvaluesOnly);
        if (es.eigenvalues().minCoeff() < -1e-12 * std::max(1.0, p.Q.norm())) {
            std::ostringstream s;
            s << "N makes the cost indefinite: Q - N R^-1 N' must be positive semidefinite, but has the eigenvalue "
              << es.eigenvalues().minCoeff();
            throw WeightError("N", s.str());
        }
    }
    p.G = p.B * Rllt.solve(p.B.transpose());
    p.G = symmetric_part(p.G);
    // Without a cross term both PBH tests are on A itself: one eigenvalue solve serves both.
    const Eigen::VectorXcd eig_A = poles(p.A);
    require_stabilizable(p.A, p.B, discrete, "(A, B)", "B", &eig_A);
    if (N.size() == 0) {
        require_detectable(p.Ar, p.Qr, discrete, "(Q, A)", "Q", true, &eig_A);
    } else {
        require_detectable(p.Ar, p.Qr, discrete, "(Q, A)", "Q", true);
    }
    return p;
}

Eigen::MatrixXd gain(const Problem& p, const Eigen::MatrixXd& S) {
    if (p.discrete)
        return (p.R + p.B.transpose() * S * p.B).ldlt().solve(p.B.transpose() * S * p.A + p.N.transpose());
    return p.R.llt().solve(p.B.transpose() * S + p.N.transpose());
}

RiccatiResult finish(const Problem& p, Eigen::MatrixXd S, const char* method) {
    RiccatiResult r;
    r.S = symmetric_part(S);
    r.K = gain(p, r.S);
    r.closed_loop_poles = poles(p.A - p.B * r.K);
    r.residual = p.discrete ? dare_residual(p.A, p.B, p.Q, p.R, p.N, r.S)
                            : care_residual(p.A, p.B, p.Q, p.R, p.N, r.S);
    r.method = method;
    return r;
}

std::string eigen_name(double re, double im, bool discrete) {
    return std::string(discrete ? "z = " : "s = ") + format_complex(re, im);
}

// S = U21 U11^-1 from the basis [U11; U21] of the stable invariant (deflating) subspace.
// A singular U11 means the subspace is not a graph: no stabilizing solution.
Eigen::MatrixXd solution_from_basis(const Eigen::MatrixXd& U, Eigen::Index n) {
    const Eigen::MatrixXd U11 = U.topLeftCorner(n, n);
    const Eigen::MatrixXd U21 = U.bottomLeftCorner(n, n);
    Eigen::PartialPivLU<Eigen::MatrixXd> lu(U11.transpose());
    const double rc = lu.rcond();
    if (!(rc > 1e3 * std::numeric_limits<double>::epsilon()))
        throw RiccatiError("", "the stable invariant subspace of the Riccati equation has a singular U11 "
                               "(reciprocal condition " + std::to_string(rc) +
                               "): there is no stabilizing solution, or it is too ill conditioned to compute");
    return lu.solve(U21.transpose()).transpose();
}

int select_open_left(const double* wr, const double*) { return *wr < 0.0 ? 1 : 0; }
int select_inside_unit(const double* ar, const double* ai, const double* beta) {
    return std::hypot(*ar, *ai) < std::abs(*beta) ? 1 : 0;
}

// CARE by the matrix sign function of the Hamiltonian H = [A, -G; -Q, -A'] (Roberts 1971;
// Byers 1987, Linear Algebra Appl. 85): Newton's iteration Z <- (c Z + (c Z)^-1) / 2 with
// determinant scaling c = |det Z|^(-1/2n) converges quadratically to sign(H), and
// (sign(H) + I) [I; S] = 0 gives S by least squares. At n = 4 it takes about 7
// iterations and a third of the time of the ordered Schur form, with residuals as small
// (5e-16 on the seesaw's LQR1, where the Schur route gives 3e-10). It returns no answer
// when an iterate is singular (eigenvalue of H at 0) or it fails to converge; the Schur
// method then names the cause.
std::optional<Eigen::MatrixXd> care_sign(const Problem& p) {
    const Eigen::Index n = p.A.rows();
    Eigen::MatrixXd Z(2 * n, 2 * n);
    Z << p.Ar, -p.G, -p.Qr, -p.Ar.transpose();
    constexpr int kMaxIterations = 60;
    bool converged = false;
    for (int k = 0; k < kMaxIterations && !converged; ++k) {
        const Eigen::PartialPivLU<Eigen::MatrixXd> lu(Z);
        // The pivots tell both |det Z| and whether Z is near singular; a condition
        // estimate would cost a fifth of the whole solve.
        const auto pivots = lu.matrixLU().diagonal().cwiseAbs();
        if (!(pivots.minCoeff() > 1e-14 * pivots.maxCoeff())) return std::nullopt;
        const double log_det = pivots.array().log().sum();
        const double c = std::exp(-log_det / static_cast<double>(2 * n));
        Eigen::MatrixXd next = 0.5 * (c * Z + lu.inverse() / c);
        const double change = (next - Z).lpNorm<1>();
        Z.swap(next);
        // Convergence is quadratic: a step of 1e-9 leaves an error near 1e-18, so stop there
        // rather than pay for one more inverse; the residual check has the last word.
        converged = change <= 1e-9 * Z.lpNorm<1>();
    }
    if (!converged || !Z.allFinite()) return std::nullopt;
    const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(n, n);
    Eigen::MatrixXd M(2 * n, n), rhs(2 * n, n);
    M << Z.topRightCorner(n, n), Z.bottomRightCorner(n, n) + I;
    rhs << Z.topLeftCorner(n, n) + I, Z.bottomLeftCorner(n, n);
    const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(M);
    if (qr.rank() < n) return std::nullopt;
    return Eigen::MatrixXd(-qr.solve(rhs));
}

// CARE by the Hamiltonian H = [A, -G; -Q, -A'] (reduced weights): its stable invariant
// subspace, from the real Schur form ordered with the n open-left-half-plane eigenvalues
// first, is spanned by [I; S] (Laub 1979, IEEE TAC 24(6)).
Eigen::MatrixXd schur_solution(const Problem& p) {
    const Eigen::Index n = p.A.rows();
    const int nn = static_cast<int>(2 * n);
    Eigen::MatrixXd H(2 * n, 2 * n);
    H << p.Ar, -p.G, -p.Qr, -p.Ar.transpose();
    const double hnorm = H.cwiseAbs().colwise().sum().maxCoeff();
    Eigen::MatrixXd U(2 * n, 2 * n);
    std::vector<double> wr(nn), wi(nn);
    std::vector<int> bwork(nn);
    // A fixed workspace of 32 per row covers dgees's blocked Hessenberg reduction (block
    // size 32 in reference LAPACK) and saves the separate workspace query.
    int sdim = 0, info = 0, lwork = 32 * nn + 64;
    std::vector<double> work(lwork);
    fortran::dgees_("V", "S", select_open_left, &nn, H.data(), &nn, &sdim, wr.data(), wi.data(), U.data(), &nn,
                    work.data(), &lwork, bwork.data(), &info, 1, 1);
    if (info != 0)
        throw RiccatiError("", "the Schur decomposition of the Hamiltonian failed (LAPACK dgees info " +
                                   std::to_string(info) + ")");
    for (int i = 0; i < nn; ++i)
        if (std::abs(wr[i]) <= 1e-10 * std::max(1.0, hnorm))
            throw RiccatiError("", "the Hamiltonian has an eigenvalue on the imaginary axis, at " +
                                       eigen_name(wr[i], wi[i], false) +
                                       ": no stabilizing solution exists (Q must weight every undamped mode of A)");
    if (sdim != n)
        throw RiccatiError("", "the Hamiltonian has " + std::to_string(sdim) + " stable eigenvalues, not n = " +
                                   std::to_string(n) + ": no stabilizing solution exists");
    return solution_from_basis(U, n);
}

// DARE by the symplectic pencil L - z M, L = [A, 0; -Q, I], M = [I, G; 0, A'] (reduced
// weights). The QZ form avoids inverting A, so a singular A (delays, pure integrators after
// discretization) is fine (Pappas, Laub & Sandell 1980, IEEE TAC 25(4)).
Eigen::MatrixXd dare_qz(const Problem& p) {
    const Eigen::Index n = p.A.rows();
    const int nn = static_cast<int>(2 * n);
    Eigen::MatrixXd L = Eigen::MatrixXd::Zero(2 * n, 2 * n), M = Eigen::MatrixXd::Zero(2 * n, 2 * n);
    L.topLeftCorner(n, n) = p.Ar;
    L.bottomLeftCorner(n, n) = -p.Qr;
    L.bottomRightCorner(n, n).setIdentity();
    M.topLeftCorner(n, n).setIdentity();
    M.topRightCorner(n, n) = p.G;
    M.bottomRightCorner(n, n) = p.Ar.transpose();
    Eigen::MatrixXd VL(2 * n, 2 * n), VR(2 * n, 2 * n);
    std::vector<double> ar(nn), ai(nn), be(nn);
    std::vector<int> bwork(nn);
    int sdim = 0, info = 0, lwork = 32 * nn + 64;  // as in schur_solution: no workspace query
    std::vector<double> work(lwork);
    fortran::dgges_("N", "V", "S", select_inside_unit, &nn, L.data(), &nn, M.data(), &nn, &sdim, ar.data(), ai.data(),
                    be.data(), VL.data(), &nn, VR.data(), &nn, work.data(), &lwork, bwork.data(), &info, 1, 1, 1);
    if (info != 0)
        throw RiccatiError("", "the QZ decomposition of the symplectic pencil failed (LAPACK dgges info " +
                                   std::to_string(info) + ")");
    for (int i = 0; i < nn; ++i) {
        const double mag = std::hypot(ar[i], ai[i]);
        if (std::abs(mag - std::abs(be[i])) <= 1e-10 * std::max(mag, std::abs(be[i])))
            throw RiccatiError("", "the symplectic pencil has an eigenvalue on the unit circle, at " +
                                       eigen_name(ar[i] / be[i], ai[i] / be[i], true) +
                                       ": no stabilizing solution exists (Q must weight every mode of A on the unit circle)");
    }
    if (sdim != n)
        throw RiccatiError("", "the symplectic pencil has " + std::to_string(sdim) +
                                   " eigenvalues inside the unit circle, not n = " + std::to_string(n) +
                                   ": no stabilizing solution exists");
    return solution_from_basis(VR, n);
}

// SLICOT SB02OD on the extended (2n + m) pencil: it never forms R^-1, so it also copes
// with a badly conditioned R (Van Dooren 1981, SIAM J. Sci. Stat. Comput. 2(2)).
Eigen::MatrixXd sb02od(const Problem& p) {
    const int n = static_cast<int>(p.A.rows()), m = static_cast<int>(p.B.cols()), pp = 0;
    const int n2 = 2 * n, lds = 2 * n + m;
    Eigen::MatrixXd A = p.A, B = p.B, Q = p.Q, R = p.R, N = p.N;
    Eigen::MatrixXd X(n, n), S(lds, lds), T(lds, n2), U(n2, n2);
    std::vector<double> alfar(n2), alfai(n2), beta(n2);
    const int ldwork = 2 * std::max({7 * (2 * n + 1) + 16, 16 * n, 2 * n + m, 3 * m}) + lds * lds;
    std::vector<double> dwork(ldwork);
    std::vector<int> iwork(std::max({1, m, 2 * n}) + 1), bwork(n2);
    double rcond = 0, tol = 0;
    int info = 0;
    const char* dico = p.discrete ? "D" : "C";
    const bool has_n = p.N.cwiseAbs().maxCoeff() > 0;
    fortran::sb02od_(dico, "B", "N", "U", has_n ? "N" : "Z", "S", &n, &m, &pp, A.data(), &n, B.data(), &n, Q.data(),
                     &n, R.data(), &m, N.data(), &n, &rcond, X.data(), &n, alfar.data(), alfai.data(), beta.data(),
                     S.data(), &lds, T.data(), &lds, U.data(), &n2, &tol, iwork.data(), dwork.data(), &ldwork,
                     bwork.data(), &info, 1, 1, 1, 1, 1, 1);
    if (info != 0) {
        static const char* const reasons[] = {
            "",
            "the extended pencil is singular",
            "the QZ algorithm failed",
            "the eigenvalues could not be reordered",
            "the eigenvalues changed in reordering: the problem is ill conditioned",
            "the pencil does not have n stable eigenvalues: there is an eigenvalue on the stability boundary",
            "U11 is singular: there is no stabilizing solution",
        };
        throw RiccatiError("", std::string("SLICOT SB02OD failed: ") +
                                   (info >= 1 && info <= 6 ? reasons[info] : "argument error") + " (info " +
                                   std::to_string(info) + ")");
    }
    return X;
}

bool is_stabilizing(const Problem& p, const RiccatiResult& r) {
    for (Eigen::Index i = 0; i < r.closed_loop_poles.size(); ++i) {
        const auto z = r.closed_loop_poles(i);
        if (p.discrete ? !(std::abs(z) < 1.0 - 1e-12) : !(z.real() < -1e-12 * std::max(1.0, std::abs(z))))
            return false;
    }
    return true;
}

// Tries the primary method, then SLICOT, keeping the best stabilizing candidate; `best`
// may come in holding an earlier candidate (the sign function's). Only a stabilizing
// solution counts: near the stability boundary a method can return a solution of the
// equation that leaves a closed-loop pole on the boundary.
template <class Primary>
RiccatiResult solve(const Problem& p, Primary primary, const char* primary_name,
                    std::optional<RiccatiResult> best = std::nullopt) {
    std::string first_error;
    auto consider = [&](RiccatiResult r) {
        if (is_stabilizing(p, r) && (!best || r.residual < best->residual)) best = std::move(r);
    };
    try {
        consider(finish(p, primary(p), primary_name));
        if (best && best->residual <= kRiccatiResidualTol) return *best;
    } catch (const RiccatiError& e) {
        first_error = e.what();
    }
    try {
        consider(finish(p, sb02od(p), "slicot-sb02od"));
    } catch (const RiccatiError&) {
    }
    if (!best)
        throw RiccatiError("", first_error.empty() ? "no method found a stabilizing solution" : first_error);
    if (!(best->residual <= kResidualLimit)) {
        std::ostringstream s;
        s << "the Riccati solution fails its residual check: relative residual " << best->residual << " > "
          << kResidualLimit << "; the problem is too ill conditioned (scale the states or weights)";
        throw RiccatiError("", s.str());
    }
    return *best;
}

}  // namespace

double care_residual(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                     const Eigen::Ref<const Eigen::MatrixXd>& Q, const Eigen::Ref<const Eigen::MatrixXd>& R,
                     const Eigen::Ref<const Eigen::MatrixXd>& N, const Eigen::Ref<const Eigen::MatrixXd>& S) {
    const Eigen::MatrixXd Nz = N.size() ? Eigen::MatrixXd(N) : Eigen::MatrixXd::Zero(B.rows(), B.cols());
    const Eigen::MatrixXd AtS = A.transpose() * S;
    const Eigen::MatrixXd SBN = S * B + Nz;
    const Eigen::MatrixXd quad = SBN * R.ldlt().solve(SBN.transpose());
    const Eigen::MatrixXd res = AtS + AtS.transpose() - quad + Q;
    const double scale = Q.norm() + 2 * AtS.norm() + quad.norm();
    return scale > 0 ? res.norm() / scale : res.norm();
}

double dare_residual(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                     const Eigen::Ref<const Eigen::MatrixXd>& Q, const Eigen::Ref<const Eigen::MatrixXd>& R,
                     const Eigen::Ref<const Eigen::MatrixXd>& N, const Eigen::Ref<const Eigen::MatrixXd>& S) {
    const Eigen::MatrixXd Nz = N.size() ? Eigen::MatrixXd(N) : Eigen::MatrixXd::Zero(B.rows(), B.cols());
    const Eigen::MatrixXd AtSA = A.transpose() * S * A;
    const Eigen::MatrixXd cross = A.transpose() * S * B + Nz;
    const Eigen::MatrixXd quad = cross * (R + B.transpose() * S * B).ldlt().solve(cross.transpose());
    const Eigen::MatrixXd res = AtSA - S - quad + Q;
    const double scale = Q.norm() + AtSA.norm() + S.norm() + quad.norm();
    return scale > 0 ? res.norm() / scale : res.norm();
}

RiccatiResult care(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                   const Eigen::Ref<const Eigen::MatrixXd>& Q, const Eigen::Ref<const Eigen::MatrixXd>& R,
                   const Eigen::Ref<const Eigen::MatrixXd>& N) {
    const Problem p = check_and_reduce(A, B, Q, R, N, false);
    std::optional<RiccatiResult> fast;
    if (const auto S = care_sign(p)) {
        RiccatiResult r = finish(p, *S, "sign");
        if (is_stabilizing(p, r)) {
            if (r.residual <= kRiccatiResidualTol) return r;
            fast = std::move(r);
        }
    }
    return solve(p, schur_solution, "schur", std::move(fast));
}

RiccatiResult dare(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                   const Eigen::Ref<const Eigen::MatrixXd>& Q, const Eigen::Ref<const Eigen::MatrixXd>& R,
                   const Eigen::Ref<const Eigen::MatrixXd>& N) {
    return solve(check_and_reduce(A, B, Q, R, N, true), dare_qz, "qz");
}

RiccatiResult care_schur(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                         const Eigen::Ref<const Eigen::MatrixXd>& Q, const Eigen::Ref<const Eigen::MatrixXd>& R,
                         const Eigen::Ref<const Eigen::MatrixXd>& N) {
    const Problem p = check_and_reduce(A, B, Q, R, N, false);
    return finish(p, schur_solution(p), "schur");
}

RiccatiResult care_slicot(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                          const Eigen::Ref<const Eigen::MatrixXd>& Q, const Eigen::Ref<const Eigen::MatrixXd>& R,
                          const Eigen::Ref<const Eigen::MatrixXd>& N) {
    const Problem p = check_and_reduce(A, B, Q, R, N, false);
    return finish(p, sb02od(p), "slicot-sb02od");
}

RiccatiResult dare_slicot(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                          const Eigen::Ref<const Eigen::MatrixXd>& Q, const Eigen::Ref<const Eigen::MatrixXd>& R,
                          const Eigen::Ref<const Eigen::MatrixXd>& N) {
    const Problem p = check_and_reduce(A, B, Q, R, N, true);
    return finish(p, sb02od(p), "slicot-sb02od");
}

}  // namespace fulcrum::core
