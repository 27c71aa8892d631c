#include "core/control/place.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "core/control/analysis.hpp"
#include "core/control/checks.hpp"
#include "core/control/errors.hpp"
#include "core/control/state_space.hpp"

// Robust pole assignment after
//   [KNV] J. Kautsky, N. K. Nichols, P. Van Dooren, "Robust pole assignment in linear state
//         feedback", Int. J. Control 41(5), 1129-1155, 1985 ("method 0");
//   [TY]  A. L. Tits, Y. Yang, "Globally convergent algorithms for robust pole assignment by
//         state feedback", IEEE Trans. Autom. Control 41(10), 1432-1452, 1996.
// KNV's parametrisation (header equations) turns pole placement into the choice of one
// eigenvector x_j per pole from the admissible subspace S_j; any nonsingular choice gives an
// exact K. TY maximise |det X| over unit columns, one column (or conjugate pair) at a time:
// no step can decrease |det X|, and they prove convergence. For real poles that
// column update is KNV's method 0 (project onto S_j the direction orthogonal to all other
// columns). For a conjugate pair we maximise |det X| exactly over the pair's eigenvector,
// which reduces to a small Hermitian eigenproblem (derived in update_pair).
//
// Single input (rank(B) = 1) uses instead
//   [V81] A. Varga, "A Schur method for pole assignment", IEEE Trans. Autom. Control 26(2),
//         517-519, 1981,
// here in complex arithmetic. Why not KNV's formula there: K = Z^+ U0' (A - X Lambda X^-1)
// has a forward error of order eps * cond(X), and for m = 1 cond(X) is fixed by the problem
// (1e6..1e9 for random 6..8-state systems); measured against a long-double reference, the
// Schur method's K stayed accurate to ~1e-13 where the KNV formula gave 1e-10..1e-7. Why not
// Ackermann: it forms the controllability matrix, whose condition number grows like
// (|A| / sigma)^n, and the polynomial p(A); it loses all accuracy for n of about 10.

namespace fulcrum::core {

namespace {

using cd = std::complex<double>;

constexpr double kPoleTol = 1e-8;   // same pole / real pole / conjugate partner (see header)
constexpr double kSweepTol = 1e-3;  // stop when a sweep raises |det X| by less than this (relative)
constexpr int kMaxSweeps = 30;      // measured: 10 sweeps on average for n <= 8, m <= 3

double pole_scale(cd p) { return std::max(1.0, std::abs(p)); }

bool same_pole(cd a, cd b) { return std::abs(a - b) <= kPoleTol * std::max(pole_scale(a), pole_scale(b)); }

std::string pole_name(cd p) { return format_complex(p.real(), p.imag()); }

bool pole_less(cd a, cd b) { return a.real() != b.real() ? a.real() < b.real() : a.imag() < b.imag(); }

// One real closed-loop pole (one column of X) or one conjugate pair lambda, conj(lambda) with
// Im lambda > 0 (two columns [Re x, Im x]).
struct Slot {
    cd lambda;
    bool pair = false;
    Eigen::Index col = 0;   // first column of X
    std::size_t group = 0;  // index of the distinct pole value (repeated poles share S_j)
};

// Validates the pole list against n and rank(B) and groups it into slots. Throws PoleError /
// NonFiniteError naming "poles".
std::vector<Slot> make_slots(const std::vector<cd>& poles, Eigen::Index n, Eigen::Index r,
                             std::size_t& n_groups) {
    const std::string ngive = "give n = " + std::to_string(n) + " poles";
    for (std::size_t i = 0; i < poles.size(); ++i) {
        const cd p = poles[i];
        if (!std::isfinite(p.real()) || !std::isfinite(p.imag())) {
            const bool nan = std::isnan(p.real()) || std::isnan(p.imag());
            throw NonFiniteError("poles", "poles(" + std::to_string(i + 1) + ") is " + (nan ? "NaN" : "infinite") +
                                              "; every pole must be a finite number");
        }
    }
    if (poles.empty()) throw PoleError("poles", "poles is empty; " + ngive);
    if (static_cast<Eigen::Index>(poles.size()) != n)
        throw PoleError("poles", "poles has " + std::to_string(poles.size()) + " entries but A is " +
                                     std::to_string(n) + "x" + std::to_string(n) + "; " + ngive +
                                     " (one per state)");

    std::vector<double> reals;
    std::vector<cd> upper, lower;
    for (const cd p : poles) {
        if (std::abs(p.imag()) <= kPoleTol * pole_scale(p)) reals.push_back(p.real());
        else if (p.imag() > 0) upper.push_back(p);
        else lower.push_back(p);
    }
    // Pair every upper-half pole with the nearest unused lower-half one that is its conjugate.
    const auto missing = [](cd p) {
        return PoleError("poles", "poles must be closed under complex conjugation: " + pole_name(p) +
                                      " is given but its conjugate " + pole_name(std::conj(p)) +
                                      " is not; add it, or make the pole real");
    };
    std::vector<bool> used(lower.size(), false);
    std::vector<cd> pairs;
    for (const cd u : upper) {
        std::size_t best = lower.size();
        double d = std::numeric_limits<double>::infinity();
        for (std::size_t k = 0; k < lower.size(); ++k) {
            const double dk = std::abs(lower[k] - std::conj(u));
            if (!used[k] && dk < d) { d = dk; best = k; }
        }
        if (best == lower.size() || !same_pole(lower[best], std::conj(u))) throw missing(u);
        used[best] = true;
        pairs.push_back(0.5 * (u + std::conj(lower[best])));  // exactly self-conjugate from here on
    }
    for (std::size_t k = 0; k < lower.size(); ++k)
        if (!used[k]) throw missing(lower[k]);

    std::sort(reals.begin(), reals.end());
    std::sort(pairs.begin(), pairs.end(), pole_less);
    std::vector<Slot> slots;
    Eigen::Index col = 0;
    for (const double p : reals) { slots.push_back({cd(p, 0.0), false, col, 0}); col += 1; }
    for (const cd p : pairs) { slots.push_back({p, true, col, 0}); col += 2; }

    // Group equal poles. A pole of multiplicity k needs k independent eigenvectors from the
    // r-dimensional S_j, so k <= rank(B) [KNV]; beyond that the closed loop would
    // need a Jordan block, whose eigenvalues are hypersensitive, and this method cannot
    // produce one.
    std::vector<std::vector<std::size_t>> members;
    for (std::size_t s = 0; s < slots.size(); ++s) {
        std::size_t g = 0;
        while (g < members.size() && !(slots[members[g][0]].pair == slots[s].pair &&
                                       same_pole(slots[members[g][0]].lambda, slots[s].lambda)))
            ++g;
        if (g == members.size()) members.emplace_back();
        members[g].push_back(s);
        slots[s].group = g;
    }
    for (const auto& group : members) {
        const auto k = static_cast<Eigen::Index>(group.size());
        const Slot& first = slots[group[0]];
        if (k > r)
            throw PoleError("poles", "pole " + pole_name(first.lambda) + (first.pair ? " (and its conjugate)" : "") +
                                         " is repeated " + std::to_string(k) + " times but rank(B) = " +
                                         std::to_string(r) +
                                         "; a pole can be placed at most rank(B) times. Spread the copies "
                                         "apart (e.g. by a few percent)");
        // Equal poles share one value, so their eigenvectors come from one subspace S_j.
        cd mean = 0.0;
        for (const std::size_t s : group) mean += slots[s].lambda;
        mean /= static_cast<double>(k);
        for (const std::size_t s : group) slots[s].lambda = mean;
    }
    n_groups = members.size();
    return slots;
}

// k orthonormal columns orthogonal to range(M) (n x c, c <= n - k). The trailing columns of
// the full Householder Q are orthogonal to range(M) even when M is rank deficient.
template <typename Mat>
Mat complement(const Mat& M, Eigen::Index n, Eigen::Index k) {
    if (M.cols() == 0) return Mat::Identity(n, n).rightCols(k);
    Eigen::HouseholderQR<Mat> qr(M);
    const Mat Q = qr.householderQ();
    return Q.rightCols(k);
}

// Orthonormal basis (n x r) of S = null(U1' (A - lambda I)) [KNV]: the vectors x
// for which (A - lambda I) x lies in range(B), i.e. the eigenvectors that some K can give
// the pole lambda. S is the orthogonal complement of range((A - lambda I)^H U1), which has
// full column rank n - r when (A, B) is controllable (PBH), so a QR factorisation gives it.
template <typename Mat>
Mat admissible_basis(const Eigen::MatrixXd& A, const Eigen::MatrixXd& U1, typename Mat::Scalar lambda) {
    const Eigen::Index n = A.rows(), r = n - U1.cols();
    if (U1.cols() == 0) return Mat::Identity(n, n);
    Mat shifted = A.cast<typename Mat::Scalar>();
    shifted.diagonal().array() -= lambda;
    const Mat M = shifted.adjoint() * U1.cast<typename Mat::Scalar>();
    return complement<Mat>(M, n, r);
}

struct Bases {
    std::vector<Eigen::MatrixXd> real;     // per group, for real poles
    std::vector<Eigen::MatrixXcd> cplx;    // per group, for pairs (S of lambda, Im lambda > 0)
};

Eigen::MatrixXd without_columns(const Eigen::MatrixXd& X, Eigen::Index j, Eigen::Index k) {
    const Eigen::Index n = X.cols();
    Eigen::MatrixXd Xo(X.rows(), n - k);
    Xo << X.leftCols(j), X.rightCols(n - j - k);
    return Xo;
}

// Real column update [KNV method 0, TY rank-one step]: with the other columns fixed,
// det X = c * (y' x) for y the unit normal to their span, so the unit x in S maximising
// |det X| is the normalised projection of y onto S.
void update_real(Eigen::MatrixXd& X, const Slot& s, const Eigen::MatrixXd& S) {
    const Eigen::Index n = X.rows();
    const Eigen::VectorXd y = complement<Eigen::MatrixXd>(without_columns(X, s.col, 1), n, 1).col(0);
    const Eigen::VectorXd g = S.transpose() * y;
    if (g.norm() > 1e-14) X.col(s.col) = S * (g / g.norm());
}

// Conjugate-pair update. With the other n - 2 columns fixed and Y = [y1 y2] an orthonormal
// basis of their complement, det X = c * det(Y' [xr xi]) for x = xr + i xi. Writing
// y = y1 + i y2 one checks
//     4 det(Y' [xr xi]) = |y^H x|^2 - |y^T x|^2,
// so over unit x = S c (S orthonormal) the objective is the Hermitian form c^H H c with
// H = g g^H - h h^H, g = S^H y, h = S^H conj(y): take the eigenvector of H whose eigenvalue
// is largest in modulus. |x| = 1 is the unit-column normalisation of the complex X = [x, conj x],
// whose determinant is (-2i) det [xr xi], so this maximises |det| of the complex X as TY do.
void update_pair(Eigen::MatrixXd& X, const Slot& s, const Eigen::MatrixXcd& S) {
    const Eigen::Index n = X.rows();
    const Eigen::MatrixXd Y = complement<Eigen::MatrixXd>(without_columns(X, s.col, 2), n, 2);
    const Eigen::VectorXcd y = Y.col(0).cast<cd>() + cd(0.0, 1.0) * Y.col(1).cast<cd>();
    const Eigen::VectorXcd g = S.adjoint() * y;
    const Eigen::VectorXcd h = S.adjoint() * y.conjugate();
    const Eigen::MatrixXcd H = g * g.adjoint() - h * h.adjoint();
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXcd> es(H);
    const auto& mu = es.eigenvalues();
    const Eigen::Index top = std::abs(mu(0)) > std::abs(mu(mu.size() - 1)) ? 0 : mu.size() - 1;
    if (std::abs(mu(top)) <= 1e-14) return;
    const Eigen::VectorXcd x = S * es.eigenvectors().col(top);
    X.col(s.col) = x.real();
    X.col(s.col + 1) = x.imag();
}

// Starting X: each eigenvector in turn is the unit vector of S_j farthest from the span of
// the ones already chosen (top right singular vector of P_perp S_j). This keeps repeated
// poles' eigenvectors independent from the start and is already a fair choice.
Eigen::MatrixXd initial_X(Eigen::Index n, const std::vector<Slot>& slots, const Bases& bases) {
    Eigen::MatrixXd X = Eigen::MatrixXd::Zero(n, n);
    for (const Slot& s : slots) {
        const Eigen::MatrixXd P = complement<Eigen::MatrixXd>(X.leftCols(s.col).eval(), n, n - s.col);
        if (!s.pair) {
            const Eigen::MatrixXd& S = bases.real[s.group];
            Eigen::JacobiSVD<Eigen::MatrixXd> svd(P.transpose() * S, Eigen::ComputeFullV);
            X.col(s.col) = S * svd.matrixV().col(0);
        } else {
            const Eigen::MatrixXcd& S = bases.cplx[s.group];
            Eigen::JacobiSVD<Eigen::MatrixXcd> svd(P.transpose().cast<cd>() * S, Eigen::ComputeFullV);
            const Eigen::VectorXcd x = S * svd.matrixV().col(0);
            X.col(s.col) = x.real();
            X.col(s.col + 1) = x.imag();
        }
    }
    return X;
}

double log_abs_det(const Eigen::MatrixXd& X) { return X.colPivHouseholderQr().logAbsDeterminant(); }

// cond_2 of the complex eigenvector matrix [.., x, conj(x), ..] with unit columns.
double eigvec_cond(const Eigen::MatrixXd& X, const std::vector<Slot>& slots) {
    Eigen::MatrixXcd Xc = X.cast<cd>();
    for (const Slot& s : slots)
        if (s.pair) {
            Xc.col(s.col) = X.col(s.col).cast<cd>() + cd(0.0, 1.0) * X.col(s.col + 1).cast<cd>();
            Xc.col(s.col + 1) = Xc.col(s.col).conjugate();
        }
    for (Eigen::Index j = 0; j < Xc.cols(); ++j) {
        const double nj = Xc.col(j).norm();
        if (nj == 0.0) return std::numeric_limits<double>::infinity();
        Xc.col(j) /= nj;
    }
    Eigen::JacobiSVD<Eigen::MatrixXcd> svd(Xc);
    const auto& sv = svd.singularValues();
    const double smin = sv(sv.size() - 1);
    return smin > 0.0 ? sv(0) / smin : std::numeric_limits<double>::infinity();
}

// Sorts `req` as poles() does and reorders `ach` so that ach(i) is matched to req(i):
// repeatedly take the closest still-unmatched (requested, achieved) pair.
void match(Eigen::VectorXcd& req, Eigen::VectorXcd& ach) {
    std::sort(req.data(), req.data() + req.size(), pole_less);
    const Eigen::Index n = req.size();
    std::vector<bool> rdone(n, false), adone(n, false);
    Eigen::VectorXcd out(n);
    for (Eigen::Index step = 0; step < n; ++step) {
        Eigen::Index bi = 0, bj = 0;
        double best = std::numeric_limits<double>::infinity();
        for (Eigen::Index i = 0; i < n; ++i) {
            if (rdone[i]) continue;
            for (Eigen::Index j = 0; j < n; ++j) {
                if (adone[j]) continue;
                const double d = std::abs(req(i) - ach(j));
                if (d < best) { best = d; bi = i; bj = j; }
            }
        }
        rdone[bi] = adone[bj] = true;
        out(bi) = ach(bj);
    }
    ach = out;
}

// K = Z^+ U0' (A - X Lambda X^-1) [KNV] for the chosen eigenvectors X.
Eigen::MatrixXd knv_gain(const Eigen::MatrixXd& A, const Eigen::MatrixXd& X, const std::vector<Slot>& slots,
                         const Eigen::MatrixXd& U0, const Eigen::MatrixXd& Zpinv, double cond) {
    const Eigen::Index n = A.rows();
    // Lambda in real block form: A_cl [xr xi] = [xr xi] [a b; -b a] for the pair a +- b i.
    Eigen::MatrixXd Lambda = Eigen::MatrixXd::Zero(n, n);
    for (const Slot& s : slots) {
        const Eigen::Index j = s.col;
        Lambda(j, j) = s.lambda.real();
        if (s.pair) {
            Lambda(j, j + 1) = s.lambda.imag();
            Lambda(j + 1, j) = -s.lambda.imag();
            Lambda(j + 1, j + 1) = s.lambda.real();
        }
    }
    // A - B K = X Lambda X^-1: solve X' M' = (X Lambda)' rather than invert X.
    Eigen::PartialPivLU<Eigen::MatrixXd> lu(X.transpose());
    if (!(lu.rcond() > 10.0 * std::numeric_limits<double>::epsilon()))
        throw PoleError("poles", "the closed-loop eigenvector matrix is numerically singular (cond ~ " +
                                     std::to_string(cond) +
                                     "): the poles are too close together for this B; move them apart");
    const Eigen::MatrixXd M = lu.solve((X * Lambda).transpose()).transpose();
    return Zpinv * (U0.transpose() * (A - M));
}

// Swaps the adjacent diagonal entries p, p+1 of the upper triangular T by a unitary rotation
// G (T <- G^H T G, Z <- Z G, g <- G^H g). G's first column is the eigenvector [c, d - a] of
// the block [a c; 0 d] for d, so the rotated block is [d *; 0 a] (as LAPACK's ztrexc).
void swap_adjacent(Eigen::MatrixXcd& T, Eigen::MatrixXcd& Z, Eigen::VectorXcd& g, Eigen::Index p) {
    const cd a = T(p, p), c = T(p, p + 1), d = T(p + 1, p + 1);
    const double nrm = std::hypot(std::abs(c), std::abs(d - a));
    if (nrm == 0.0) return;  // equal eigenvalues, nothing to swap
    const cd x = c / nrm, y = (d - a) / nrm;
    Eigen::Matrix2cd G;
    G << x, -std::conj(y), y, std::conj(x);
    T.middleCols(p, 2) = (T.middleCols(p, 2) * G).eval();
    T.middleRows(p, 2) = (G.adjoint() * T.middleRows(p, 2)).eval();
    T(p, p) = d;
    T(p + 1, p + 1) = a;
    T(p + 1, p) = 0.0;
    Z.middleCols(p, 2) = (Z.middleCols(p, 2) * G).eval();
    g.segment(p, 2) = (G.adjoint() * g.segment(p, 2)).eval();
}

// Single-input gain k (1 x n, u = -k x) for A - b k [V81]. With the Schur form
// A - b k = Z T Z^H and g = Z^H b, the last diagonal entry t of T is moved to lambda by the
// feedback phi e_n' (phi = (t - lambda) / g_n), which changes only T's last column, so T stays
// triangular; lambda is then rotated up to the top of the unassigned block and the next
// pole goes to the new last entry. g_n != 0 because the unassigned block stays controllable
// (feedback keeps (A, b) controllable, and e_n' is a left eigenvector of the triangular
// block). Like Varga, the pole nearest to t is placed first, which keeps each |phi| small.
// The self-conjugate set makes the exact k real; the imaginary part left is rounding.
Eigen::RowVectorXd place_single_input(const Eigen::MatrixXd& A, const Eigen::VectorXd& b,
                                      const std::vector<Slot>& slots) {
    const Eigen::Index n = A.rows();
    std::vector<cd> todo;
    for (const Slot& s : slots) {
        todo.push_back(s.lambda);
        if (s.pair) todo.push_back(std::conj(s.lambda));
    }
    Eigen::ComplexSchur<Eigen::MatrixXcd> schur(A.cast<cd>());
    Eigen::MatrixXcd T = schur.matrixT(), Z = schur.matrixU();
    Eigen::VectorXcd g = Z.adjoint() * b.cast<cd>();
    Eigen::RowVectorXcd k = Eigen::RowVectorXcd::Zero(n);
    const Eigen::Index last = n - 1;
    for (Eigen::Index i = 0; i < n; ++i) {
        std::size_t pick = 0;
        for (std::size_t j = 1; j < todo.size(); ++j)
            if (std::abs(todo[j] - T(last, last)) < std::abs(todo[pick] - T(last, last))) pick = j;
        const cd lambda = todo[pick];
        todo.erase(todo.begin() + static_cast<std::ptrdiff_t>(pick));
        if (g(last) == 0.0)
            throw NotControllableError("B", "(A, B) is not controllable: a mode of A cannot be moved by B");
        const cd phi = (T(last, last) - lambda) / g(last);
        T.col(last) -= phi * g;
        T(last, last) = lambda;
        k += phi * Z.col(last).adjoint();  // Z (T - g phi e_n') Z^H = A - b (k + phi e_n' Z^H)
        for (Eigen::Index p = last - 1; p >= i; --p) swap_adjacent(T, Z, g, p);
    }
    return k.real();
}

}  // namespace

PlaceResult place(const Eigen::Ref<const Eigen::MatrixXd>& A_in, const Eigen::Ref<const Eigen::MatrixXd>& B_in,
                  const std::vector<std::complex<double>>& poles_in) {
    check_ab(A_in, B_in);
    const Eigen::MatrixXd A = A_in, B = B_in;
    const Eigen::Index n = A.rows();

    // B = U diag(sigma) V'. Only its column space matters for what A - B K can be, so the
    // design works with r = rank(B) directions: U0 = U(:, 1:r), U1 = U(:, r+1:n), and
    // Z^+ = V_r diag(1/sigma_r), which also makes K the minimum-norm gain for the chosen
    // A - B K (its rows are orthogonal to null(B)). This handles rank(B) < m.
    const Eigen::Index r = rank(B);
    std::size_t n_groups = 0;
    const std::vector<Slot> slots = make_slots(poles_in, n, r, n_groups);
    try {
        require_controllable(A, B, "B");
    } catch (const NotControllableError& e) {
        throw NotControllableError("B", std::string(e.what()) +
                                            "; pole placement needs every mode of A reachable from B "
                                            "(add an input that acts on it, or remove the mode from the model)");
    }
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(B, Eigen::ComputeFullU | Eigen::ComputeFullV);
    const Eigen::MatrixXd U0 = svd.matrixU().leftCols(r);
    const Eigen::MatrixXd U1 = svd.matrixU().rightCols(n - r);
    const Eigen::MatrixXd Zpinv =
        svd.matrixV().leftCols(r) * svd.singularValues().head(r).cwiseInverse().asDiagonal();

    Bases bases;
    bases.real.resize(n_groups);
    bases.cplx.resize(n_groups);
    for (const Slot& s : slots) {
        if (s.pair) {
            if (bases.cplx[s.group].size() == 0) bases.cplx[s.group] = admissible_basis<Eigen::MatrixXcd>(A, U1, s.lambda);
        } else if (bases.real[s.group].size() == 0) {
            bases.real[s.group] = admissible_basis<Eigen::MatrixXd>(A, U1, s.lambda.real());
        }
    }

    PlaceResult res;
    Eigen::MatrixXd X = initial_X(n, slots, bases);
    res.initial_eigvec_cond = eigvec_cond(X, slots);
    if (r == 1) {
        // Every S_j is a line: X is determined (it is computed only for eigvec_cond) and K is
        // unique. The reduced problem has b = U0 (unit vector), so B K = U0 k for K = Z^+ k.
        res.method = "single-input";
        res.eigvec_cond = res.initial_eigvec_cond;
        res.K = Zpinv * place_single_input(A, U0.col(0), slots);
    } else {
        res.method = "knv0";
        // |det X| is TY's proxy for cond(X); the two usually improve together but not always,
        // so the iterate with the smallest cond_2 is kept (one n x n SVD per sweep). A
        // tighter kSweepTol was measured not to lower the final cond (it only adds sweeps).
        double ld = log_abs_det(X);
        Eigen::MatrixXd best = X;
        double best_cond = res.initial_eigvec_cond;
        for (int sweep = 1; sweep <= kMaxSweeps; ++sweep) {
            for (const Slot& s : slots) {
                if (s.pair) update_pair(X, s, bases.cplx[s.group]);
                else update_real(X, s, bases.real[s.group]);
            }
            res.iterations = sweep;
            const double ld_new = log_abs_det(X);
            // |det X| never decreases [TY]; stop once a whole sweep gains less than kSweepTol.
            const bool converged = std::isfinite(ld) && ld_new - ld < std::log1p(kSweepTol);
            ld = ld_new;
            const double c = eigvec_cond(X, slots);
            if (c < best_cond) { best_cond = c; best = X; }
            if (converged) break;
        }
        X = best;
        res.eigvec_cond = eigvec_cond(X, slots);
        res.K = knv_gain(A, X, slots, U0, Zpinv, res.eigvec_cond);
    }
    if (!res.K.allFinite())
        throw PoleError("poles", "the gain came out non-finite: the poles are too close together for this B; "
                                 "move them apart");

    // Verify instead of trusting the construction: the report carries the actual error.
    res.requested = Eigen::Map<const Eigen::VectorXcd>(poles_in.data(), n);
    res.achieved = poles(A - B * res.K);
    match(res.requested, res.achieved);
    for (Eigen::Index i = 0; i < n; ++i) {
        const double d = std::abs(res.achieved(i) - res.requested(i));
        res.max_abs_error = std::max(res.max_abs_error, d);
        res.max_rel_error = std::max(res.max_rel_error, d / pole_scale(res.requested(i)));
    }
    return res;
}

}  // namespace fulcrum::core
