#include "core/control/analysis.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/control/checks.hpp"
#include "core/control/errors.hpp"
#include "core/control/state_space.hpp"

namespace fulcrum::core {

namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();

// Smallest singular value of the complex matrix M, relative to the scale of the pair, is
// what the PBH test compares. The tolerance allows for the eigenvalue's own rounding error
// (of order eps |A|) amplified by the problem size.
// Rank is revealed by Householder QR with column pivoting of the tall M^H: its last
// diagonal entry estimates sigma_min(M) (Golub & Van Loan 5.4.2). It is several times
// faster than an SVD, and the PBH test runs on every design.
bool pbh_rank_deficient(const Eigen::MatrixXcd& M, double scale) {
    const Eigen::MatrixXcd Mh = M.rows() <= M.cols() ? Eigen::MatrixXcd(M.adjoint()) : M;
    Eigen::ColPivHouseholderQR<Eigen::MatrixXcd> qr(Mh);
    const Eigen::Index k = std::min(Mh.rows(), Mh.cols());
    const double smallest = std::abs(qr.matrixQR()(k - 1, k - 1));
    const double tol = 1e3 * static_cast<double>(std::max(M.rows(), M.cols())) * kEps * std::max(1.0, scale);
    return smallest <= tol;
}

// Distinct eigenvalues of A (one of each conjugate pair is enough for the PBH test: the
// rank at conj(s) is the rank at s). Close eigenvalues are tested once each.
// With only_unstable set, stable modes are skipped: stabilizability and detectability
// only ask about the others, and the solvers call those tests on every design.
enum class Modes { all, unstable_continuous, unstable_discrete };

std::vector<std::complex<double>> pbh_candidates(const Eigen::Ref<const Eigen::MatrixXd>& A, Modes which,
                                                 const Eigen::VectorXcd* eigenvalues) {
    const Eigen::VectorXcd ev = eigenvalues ? *eigenvalues : poles(A);
    std::vector<std::complex<double>> out;
    for (Eigen::Index i = 0; i < ev.size(); ++i) {
        if (ev(i).imag() < 0) continue;
        if (which == Modes::unstable_continuous && ev(i).real() < 0) continue;
        if (which == Modes::unstable_discrete && std::abs(ev(i)) < 1) continue;
        out.push_back(ev(i));
    }
    return out;
}

std::vector<std::complex<double>> failing_modes(const Eigen::Ref<const Eigen::MatrixXd>& A,
                                                const Eigen::Ref<const Eigen::MatrixXd>& X,
                                                bool stacked_below, Modes which = Modes::all,
                                                const Eigen::VectorXcd* eigenvalues = nullptr) {
    const Eigen::Index n = A.rows();
    const double scale = std::max(A.norm(), X.norm());
    std::vector<std::complex<double>> out;
    for (const auto& s : pbh_candidates(A, which, eigenvalues)) {
        Eigen::MatrixXcd shifted = A.cast<std::complex<double>>();
        shifted.diagonal().array() -= s;
        Eigen::MatrixXcd M;
        if (stacked_below) {
            M.resize(n + X.rows(), n);
            M << shifted, X.cast<std::complex<double>>();
        } else {
            M.resize(n, n + X.cols());
            M << shifted, X.cast<std::complex<double>>();
        }
        if (pbh_rank_deficient(M, scale)) {
            out.push_back(s);
            if (s.imag() > 0) out.push_back(std::conj(s));
        }
    }
    return out;
}

std::string mode_name(std::complex<double> s, bool discrete) {
    return std::string(discrete ? "z = " : "s = ") + format_complex(s.real(), s.imag());
}

}  // namespace

Eigen::VectorXcd poles(const Eigen::Ref<const Eigen::MatrixXd>& A) {
    require_square("A", A);
    require_finite("A", A);
    Eigen::EigenSolver<Eigen::MatrixXd> es(A, false);
    Eigen::VectorXcd ev = es.eigenvalues();
    std::sort(ev.data(), ev.data() + ev.size(), [](const auto& a, const auto& b) {
        return a.real() != b.real() ? a.real() < b.real() : a.imag() < b.imag();
    });
    return ev;
}

Eigen::MatrixXd ctrb(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B) {
    check_ab(A, B);
    const Eigen::Index n = A.rows(), m = B.cols();
    Eigen::MatrixXd Co(n, n * m);
    Co.leftCols(m) = B;
    for (Eigen::Index k = 1; k < n; ++k) Co.middleCols(k * m, m) = A * Co.middleCols((k - 1) * m, m);
    return Co;
}

Eigen::MatrixXd obsv(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& C) {
    const Eigen::MatrixXd Ct = C.transpose();
    check_ab(A.transpose(), Ct);
    return ctrb(A.transpose(), Ct).transpose();
}

Eigen::Index rank(const Eigen::Ref<const Eigen::MatrixXd>& M, double tol) {
    if (M.size() == 0) return 0;
    require_finite("M", M);
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(M);
    const auto& s = svd.singularValues();
    if (tol < 0) tol = static_cast<double>(std::max(M.rows(), M.cols())) * kEps * s(0);
    return (s.array() > tol).count();
}

std::vector<std::complex<double>> uncontrollable_modes(const Eigen::Ref<const Eigen::MatrixXd>& A,
                                                       const Eigen::Ref<const Eigen::MatrixXd>& B) {
    check_ab(A, B);
    return failing_modes(A, B, false);
}

namespace {
void unobservable_modes_check(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& C) {
    require_square("A", A);
    require_finite("A", A);
    if (C.cols() != A.rows() || C.rows() == 0)
        throw DimensionError("C", "C is " + shape_string(C) + " but must have " +
                                      std::to_string(A.rows()) + " columns and at least one row");
    require_finite("C", C);
}
}  // namespace

std::vector<std::complex<double>> unobservable_modes(const Eigen::Ref<const Eigen::MatrixXd>& A,
                                                     const Eigen::Ref<const Eigen::MatrixXd>& C) {
    unobservable_modes_check(A, C);
    return failing_modes(A, C, true);
}

bool is_controllable(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B) {
    return uncontrollable_modes(A, B).empty();
}

bool is_observable(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& C) {
    return unobservable_modes(A, C).empty();
}

bool is_stable_pole(std::complex<double> s, bool discrete) {
    return discrete ? std::abs(s) < 1.0 : s.real() < 0.0;
}

namespace {
Modes unstable(bool discrete) { return discrete ? Modes::unstable_discrete : Modes::unstable_continuous; }

std::vector<std::complex<double>> unstable_uncontrollable(const Eigen::Ref<const Eigen::MatrixXd>& A,
                                                          const Eigen::Ref<const Eigen::MatrixXd>& B, bool discrete,
                                                          const Eigen::VectorXcd* eigenvalues = nullptr) {
    check_ab(A, B);
    return failing_modes(A, B, false, unstable(discrete), eigenvalues);
}

std::vector<std::complex<double>> unstable_unobservable(const Eigen::Ref<const Eigen::MatrixXd>& A,
                                                        const Eigen::Ref<const Eigen::MatrixXd>& C, bool discrete,
                                                        const Eigen::VectorXcd* eigenvalues = nullptr) {
    unobservable_modes_check(A, C);
    return failing_modes(A, C, true, unstable(discrete), eigenvalues);
}
}  // namespace

bool is_stabilizable(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                     bool discrete) {
    return unstable_uncontrollable(A, B, discrete).empty();
}

bool is_detectable(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& C,
                   bool discrete) {
    return unstable_unobservable(A, C, discrete).empty();
}

void require_stabilizable(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                          bool discrete, const std::string& pair, const std::string& field,
                          const Eigen::VectorXcd* eigenvalues) {
    const auto bad = unstable_uncontrollable(A, B, discrete, eigenvalues);
    if (!bad.empty())
        throw NotStabilizableError(field, pair + " is not stabilizable: mode at " + mode_name(bad.front(), discrete) +
                                                  " is uncontrollable and not stable");
}

void require_detectable(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& C,
                        bool discrete, const std::string& pair, const std::string& field, bool boundary_ok,
                        const Eigen::VectorXcd* eigenvalues) {
    for (const auto& s : unstable_unobservable(A, C, discrete, eigenvalues)) {
        const double margin = discrete ? std::abs(s) - 1.0 : s.real();
        if (boundary_ok && std::abs(margin) <= 1e-10 * std::max(1.0, std::abs(s))) continue;
        throw NotDetectableError(field, pair + " is not detectable: mode at " + mode_name(s, discrete) +
                                            " is unobservable and unstable");
    }
}

void require_controllable(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                          const std::string& field) {
    const auto modes = uncontrollable_modes(A, B);
    if (!modes.empty())
        throw NotControllableError(field, "(A, B) is not controllable: mode at " + mode_name(modes.front(), false) +
                                              " is uncontrollable");
}

}  // namespace fulcrum::core
