#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <complex>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "core/control/analysis.hpp"
#include "core/control/errors.hpp"
#include "core/control/lapack.hpp"
#include "core/control/place.hpp"
#include "support/seed_values.hpp"

using namespace fulcrum::core;
using fulcrum::test::pole_set_rel_error;
using fulcrum::test::random_matrix;
using fulcrum::test::rel_error;
using fulcrum::test::seed_values;
using fulcrum::test::to_matrix;
using fulcrum::test::to_poles;

namespace {

using cd = std::complex<double>;

Eigen::VectorXcd as_vector(const std::vector<cd>& p) {
    return Eigen::Map<const Eigen::VectorXcd>(p.data(), static_cast<Eigen::Index>(p.size()));
}

std::vector<cd> as_list(const Eigen::VectorXcd& p) { return {p.data(), p.data() + p.size()}; }

// Random stable pole set of size n: npairs conjugate pairs (Re in [-10, -1], Im in [0.5, 5])
// and real poles in [-10, -1], every two at least 0.5 apart.
std::vector<cd> random_poles(Eigen::Index n, int npairs, unsigned seed) {
    std::mt19937 gen(seed);
    std::uniform_real_distribution<double> re(-10.0, -1.0), im(0.5, 5.0);
    for (;;) {
        std::vector<cd> p;
        for (int k = 0; k < npairs; ++k) {
            const cd z(re(gen), im(gen));
            p.push_back(z);
            p.push_back(std::conj(z));
        }
        while (static_cast<Eigen::Index>(p.size()) < n) p.push_back(re(gen));
        bool separated = true;
        for (std::size_t i = 0; i < p.size(); ++i)
            for (std::size_t j = i + 1; j < p.size(); ++j) separated = separated && std::abs(p[i] - p[j]) >= 0.5;
        if (separated) return p;
    }
}

// SLICOT SB01BD (Varga's Schur method, an independent implementation): A + B F gets the poles,
// so K = -F. DICO 'C' with ALPHA = -1e300: no eigenvalue of A has real part below ALPHA, so
// none is kept fixed (NFP = 0) and all n are assigned (NAP = n).
struct Sb01bd {
    Eigen::MatrixXd K;
    int info = -99, nap = -1, nfp = -1, nup = -1;
};

Sb01bd sb01bd(const Eigen::MatrixXd& A0, const Eigen::MatrixXd& B0, const std::vector<cd>& p) {
    int n = static_cast<int>(A0.rows()), m = static_cast<int>(B0.cols()), np = n;
    Eigen::MatrixXd A = A0, B = B0, F(m, n), Z(n, n);
    std::vector<double> wr, wi;  // conjugate pairs consecutive
    for (const cd z : p) {
        if (z.imag() < 0) continue;
        wr.push_back(z.real());
        wi.push_back(z.imag());
        if (z.imag() > 0) {
            wr.push_back(z.real());
            wi.push_back(-z.imag());
        }
    }
    const double alpha = -1e300, tol = 0.0;
    int iwarn = 0, ldwork = 4 * std::max({1, 5 * m, 5 * n, 2 * n + 4 * m});
    std::vector<double> dwork(ldwork);
    Sb01bd out;
    fortran::sb01bd_("C", &n, &m, &np, &alpha, A.data(), &n, B.data(), &n, wr.data(), wi.data(), &out.nfp, &out.nap,
                     &out.nup, F.data(), &m, Z.data(), &n, &tol, dwork.data(), &ldwork, &iwarn, &out.info, 1);
    out.K = -F;
    return out;
}

// cond_2 of the unit-column eigenvector matrix of M, from Eigen's EigenSolver (independent of
// place()). The closed-loop poles move by about this times |dM| when M = A - B K is perturbed.
double eigvec_cond_of(const Eigen::MatrixXd& M) {
    Eigen::EigenSolver<Eigen::MatrixXd> es(M);
    Eigen::MatrixXcd V = es.eigenvectors();
    for (Eigen::Index j = 0; j < V.cols(); ++j) V.col(j).normalize();
    Eigen::JacobiSVD<Eigen::MatrixXcd> svd(V);
    const auto& s = svd.singularValues();
    return s(0) / s(s.size() - 1);
}

// Ackermann's formula K = e_n' ctrb(A, b)^-1 p(A) in long double (64-bit mantissa). Useless as
// a method (cond(ctrb) grows like (|A| / sigma)^n) but, with three more digits than double and
// a different algorithm, an independent reference for the single-input gain at n <= 8.
Eigen::MatrixXd ackermann_long_double(const Eigen::MatrixXd& A, const Eigen::MatrixXd& b, const std::vector<cd>& p) {
    using ML = Eigen::Matrix<long double, Eigen::Dynamic, Eigen::Dynamic>;
    using cl = std::complex<long double>;
    const Eigen::Index n = A.rows();
    std::vector<cl> c(1, 1.0L);  // coefficients of prod (s - p_i), c[k] of s^k
    for (const cd z : p) {
        std::vector<cl> d(c.size() + 1, 0.0L);
        for (std::size_t i = 0; i < c.size(); ++i) {
            d[i + 1] += c[i];
            d[i] -= cl(z.real(), z.imag()) * c[i];
        }
        c = d;
    }
    const ML Al = A.cast<long double>();
    ML pA = ML::Zero(n, n), Ak = ML::Identity(n, n), C(n, n);
    for (Eigen::Index k = 0; k <= n; ++k) {
        pA += c[k].real() * Ak;
        Ak = Ak * Al;
    }
    ML v = b.cast<long double>();
    for (Eigen::Index k = 0; k < n; ++k) {
        C.col(k) = v;
        v = Al * v;
    }
    const ML last_row_of_inverse = C.fullPivLu().inverse().row(n - 1);
    return (last_row_of_inverse * pA).cast<double>();
}

// Dimension of the eigenspace of M at s: n - rank(M - s I).
Eigen::Index geometric_multiplicity(const Eigen::MatrixXd& M, cd s) {
    Eigen::MatrixXcd shifted = M.cast<cd>();
    shifted.diagonal().array() -= s;
    Eigen::JacobiSVD<Eigen::MatrixXcd> svd(shifted);
    const auto& sv = svd.singularValues();
    return (sv.array() <= 1e-8 * sv(0)).count();
}

template <typename E>
void check_throws(const std::function<void()>& f, const std::string& field, const std::string& phrase) {
    try {
        f();
        FAIL("no exception thrown");
    } catch (const E& e) {
        CHECK(e.field() == field);
        CHECK_THAT(std::string(e.what()), Catch::Matchers::Contains(phrase));
    }
}

Eigen::MatrixXd seesaw_A() { return to_matrix(seed_values()["seesaw"]["A"]); }
Eigen::MatrixXd seesaw_B() { return to_matrix(seed_values()["seesaw"]["B"]); }

}  // namespace

// ---------------------------------------------------------------- reference values

TEST_CASE("place reproduces the Octave gains of the seesaw (SFC1, SFC2)", "[place]") {
    const auto& s = seed_values()["seesaw"];
    const Eigen::MatrixXd A = seesaw_A(), B = seesaw_B();
    REQUIRE(s["place"].size() == 2);
    for (const auto& c : s["place"]) {
        SECTION(c["name"].get<std::string>()) {
            const Eigen::VectorXcd p = to_poles(c["poles"]);
            const PlaceResult r = place(A, B, as_list(p));
            CHECK(rel_error(r.K, to_matrix(c["K"])) < 1e-6);
            CHECK(pole_set_rel_error(poles(A - B * r.K), p) < 1e-8);
            CHECK(r.method == "single-input");
            CHECK(r.iterations == 0);
            CHECK(r.max_rel_error < 1e-8);
        }
    }
}

TEST_CASE("place: requested poles sorted as poles() sorts, achieved matched to them", "[place]") {
    const Eigen::MatrixXd A = seesaw_A(), B = seesaw_B();
    const std::vector<cd> p = {{-7, 0}, {-1.7025, -1.1532}, {-13.5729, 0}, {-1.7025, 1.1532}};
    const PlaceResult r = place(A, B, p);
    const Eigen::VectorXcd expected = (Eigen::VectorXcd(4) << cd(-13.5729, 0), cd(-7, 0), cd(-1.7025, -1.1532),
                                       cd(-1.7025, 1.1532)).finished();
    CHECK((r.requested - expected).norm() == 0.0);
    double worst = 0.0;
    for (Eigen::Index i = 0; i < 4; ++i) worst = std::max(worst, std::abs(r.achieved(i) - expected(i)));
    CHECK(worst < 1e-9);
    CHECK(r.max_abs_error == Approx(worst).margin(1e-15));
    CHECK(pole_set_rel_error(r.achieved, poles(A - B * r.K)) < 1e-14);
}

// ---------------------------------------------------------------- hand-computable cases

TEST_CASE("place on a double integrator matches the characteristic polynomial", "[place]") {
    // A - B K = [0 1; -k1 -k2] has s^2 + k2 s + k1, so K = [p1 p2, -(p1 + p2)].
    const Eigen::MatrixXd A = (Eigen::MatrixXd(2, 2) << 0, 1, 0, 0).finished();
    const Eigen::MatrixXd B = (Eigen::MatrixXd(2, 1) << 0, 1).finished();
    SECTION("real poles -2, -3: s^2 + 5 s + 6") {
        const PlaceResult r = place(A, B, {-2.0, -3.0});
        CHECK(rel_error(r.K, (Eigen::MatrixXd(1, 2) << 6, 5).finished()) < 1e-12);
    }
    SECTION("pair -1 +- 2i: s^2 + 2 s + 5") {
        const PlaceResult r = place(A, B, {{-1, 2}, {-1, -2}});
        CHECK(rel_error(r.K, (Eigen::MatrixXd(1, 2) << 5, 2).finished()) < 1e-12);
    }
}

TEST_CASE("place on a companion-form system: K is the coefficient difference", "[place]") {
    // Open loop s^3 + 3 s^2 - 2 s + 1; wanted (s + 1)(s^2 + 4 s + 5) = s^3 + 5 s^2 + 9 s + 5,
    // and the last row of A - B K is -[1 + k1, -2 + k2, 3 + k3], so K = [4, 11, 2].
    const Eigen::MatrixXd A = (Eigen::MatrixXd(3, 3) << 0, 1, 0, 0, 0, 1, -1, 2, -3).finished();
    const Eigen::MatrixXd B = (Eigen::MatrixXd(3, 1) << 0, 0, 1).finished();
    const PlaceResult r = place(A, B, {{-2, 1}, {-1, 0}, {-2, -1}});
    CHECK(rel_error(r.K, (Eigen::MatrixXd(1, 3) << 4, 11, 2).finished()) < 1e-12);
}

TEST_CASE("place on a discrete double integrator (poles in z)", "[place]") {
    // A = [1 T; 0 1], B = [T^2/2; T]: trace(A - B K) = 2 - k1 T^2/2 - k2 T, det = 1 - k2 T + k1 T^2/2.
    // For z = 0.5, 0.6 (sum 1.1, product 0.3) and T = 0.1: k1 = 20, k2 = 8.
    const double T = 0.1;
    const Eigen::MatrixXd A = (Eigen::MatrixXd(2, 2) << 1, T, 0, 1).finished();
    const Eigen::MatrixXd B = (Eigen::MatrixXd(2, 1) << T * T / 2, T).finished();
    const PlaceResult r = place(A, B, {0.5, 0.6});
    CHECK(rel_error(r.K, (Eigen::MatrixXd(1, 2) << 20, 8).finished()) < 1e-10);
}

TEST_CASE("place with n = 1 and a rank-one B gives the minimum-norm gain", "[place]") {
    // 2 - B K = -3 with B = [1 1]: B K = 5, minimum-norm K = [2.5; 2.5].
    const Eigen::MatrixXd A = Eigen::MatrixXd::Constant(1, 1, 2.0);
    const PlaceResult r = place(A, Eigen::MatrixXd::Ones(1, 2), {-3.0});
    CHECK(rel_error(r.K, Eigen::MatrixXd::Constant(2, 1, 2.5)) < 1e-14);
}

TEST_CASE("place with B = I makes A - B K normal (perfectly conditioned eigenvectors)", "[place]") {
    // With B = I every eigenvector matrix is admissible; the optimum is orthogonal X, which
    // makes A - B K symmetric for real poles and normal for a pair.
    SECTION("real poles") {
        const Eigen::MatrixXd A = random_matrix(4, 4, 8);
        const PlaceResult r = place(A, Eigen::MatrixXd::Identity(4, 4), {-1.0, -2.0, -3.0, -4.0});
        const Eigen::MatrixXd M = A - r.K;
        CHECK((M - M.transpose()).norm() < 1e-10 * M.norm());
        CHECK(r.eigvec_cond == Approx(1.0).epsilon(1e-8));
        CHECK(r.method == "knv0");
        CHECK(r.iterations >= 1);
    }
    SECTION("a pair and a real pole") {
        const Eigen::MatrixXd A = random_matrix(3, 3, 7);
        const PlaceResult r = place(A, Eigen::MatrixXd::Identity(3, 3), {{-1, 0}, {-2, 3}, {-2, -3}});
        const Eigen::MatrixXd M = A - r.K;
        CHECK((M * M.transpose() - M.transpose() * M).norm() < 1e-10 * M.squaredNorm());
        CHECK(eigvec_cond_of(M) == Approx(1.0).epsilon(1e-8));
        CHECK(pole_set_rel_error(poles(M), (Eigen::VectorXcd(3) << cd(-1, 0), cd(-2, 3), cd(-2, -3)).finished()) <
              1e-12);
    }
}

// ---------------------------------------------------------------- random systems

// Single-input pole placement on random systems gets ill-conditioned quickly with n: the
// closed loop's eigenvector matrix is Vandermonde-like and for n = 6..8 its condition number
// kappa reaches 1e7..1e9, where no method can reach 1e-6: even the exact gain rounded to
// double misses by kappa * eps * |B K| (see the "ill-conditioned" case below, which covers
// those draws against a long-double reference). So single-input draws are kept when the
// closed loop that SB01BD computes, independently of place(), has kappa <= 1e6.
TEST_CASE("place achieves random stable pole sets (n = 2..8, m = 1..3)", "[place]") {
    int cases = 0, redrawn = 0;
    double worst = 0.0;
    for (Eigen::Index n = 2; n <= 8; ++n)
        for (Eigen::Index m = 1; m <= std::min<Eigen::Index>(3, n); ++m)
            for (int k = 0; k < 5; ++k) {
                unsigned seed = static_cast<unsigned>(10000 * n + 1000 * m + 10 * k);
                const int npairs = k % static_cast<int>(n / 2 + 1);
                Eigen::MatrixXd A, B;
                std::vector<cd> p;
                bool drawn = false;
                for (int attempt = 0; attempt < 50 && !drawn; ++attempt, seed += 7) {
                    A = random_matrix(n, n, seed);
                    B = random_matrix(n, m, seed + 1);
                    p = random_poles(n, npairs, seed + 2);
                    drawn = m > 1;
                    if (!drawn) {
                        const Sb01bd ref = sb01bd(A, B, p);
                        drawn = ref.info == 0 && eigvec_cond_of(A - B * ref.K) <= 1e6;
                        if (!drawn) ++redrawn;
                    }
                }
                REQUIRE(drawn);
                INFO("n = " << n << ", m = " << m << ", seed = " << seed);
                const PlaceResult r = place(A, B, p);
                const double err = pole_set_rel_error(poles(A - B * r.K), as_vector(p));
                CHECK(err < 1e-6);
                CHECK(r.max_rel_error < 1e-6);
                CHECK(r.method == (m == 1 ? "single-input" : "knv0"));
                CHECK((m == 1) == (r.iterations == 0));
                CHECK(r.iterations <= 30);
                worst = std::max(worst, err);
                ++cases;
            }
    CHECK(cases == 100);
    CHECK(redrawn <= 60);  // 44 of the single-input draws are redrawn, nearly all with n >= 6
    CHECK(worst < 1e-6);
}

TEST_CASE("place on ill-conditioned single-input systems: K accurate to a long-double reference", "[place]") {
    // The draws the random test above rejects (kappa > 1e6, up to 1e10 here). The gain is a
    // much better conditioned function of the data than the closed-loop poles: place's K must
    // match the long-double reference closely, and its poles must be about as accurate as
    // those of the reference gain rounded to double (the best any double-precision K can do).
    int cases = 0;
    for (Eigen::Index n = 5; n <= 8; ++n)
        for (unsigned seed = 1, found = 0; seed <= 40 && found < 6; ++seed) {
            const unsigned s = 500 * seed + static_cast<unsigned>(n);
            const Eigen::MatrixXd A = random_matrix(n, n, s), B = random_matrix(n, 1, s + 1);
            const std::vector<cd> p = random_poles(n, static_cast<int>(seed % 3), s + 2);
            const Sb01bd ref = sb01bd(A, B, p);
            REQUIRE(ref.info == 0);
            if (eigvec_cond_of(A - B * ref.K) <= 1e6) continue;
            INFO("n = " << n << ", seed = " << s);
            const PlaceResult r = place(A, B, p);
            const Eigen::MatrixXd K_exact = ackermann_long_double(A, B, p);
            CHECK(rel_error(r.K, K_exact) < 1e-10);
            const double err = pole_set_rel_error(poles(A - B * r.K), as_vector(p));
            const double exact_err = pole_set_rel_error(poles(A - B * K_exact), as_vector(p));
            CHECK(err <= 30.0 * exact_err + 1e-13);
            ++found;
            ++cases;
        }
    CHECK(cases == 21);  // 6 each for n = 6, 7, 8; only 3 of the n = 5 draws are ill-conditioned
}

// ---------------------------------------------------------------- multi-input

TEST_CASE("place (m > 1): a pole repeated up to rank(B) times", "[place]") {
    SECTION("m = 2: -1, -1, -2, -2") {
        const Eigen::MatrixXd A = random_matrix(4, 4, 21), B = random_matrix(4, 2, 22);
        const std::vector<cd> p = {-1.0, -1.0, -2.0, -2.0};
        const PlaceResult r = place(A, B, p);
        const Eigen::MatrixXd M = A - B * r.K;
        CHECK(pole_set_rel_error(poles(M), as_vector(p)) < 1e-8);
        CHECK(geometric_multiplicity(M, -1.0) == 2);  // not a Jordan block
        CHECK(geometric_multiplicity(M, -2.0) == 2);
        CHECK(r.eigvec_cond < 1e3);
    }
    SECTION("m = 3: -3 three times and a pair") {
        const Eigen::MatrixXd A = random_matrix(5, 5, 31), B = random_matrix(5, 3, 32);
        const std::vector<cd> p = {-3.0, {-1, 1}, -3.0, {-1, -1}, -3.0};
        const PlaceResult r = place(A, B, p);
        const Eigen::MatrixXd M = A - B * r.K;
        CHECK(pole_set_rel_error(poles(M), as_vector(p)) < 1e-8);
        CHECK(geometric_multiplicity(M, -3.0) == 3);
        CHECK(r.eigvec_cond < 1e3);
    }
    SECTION("m = 2: the pair -1 +- 2i twice") {
        const Eigen::MatrixXd A = random_matrix(4, 4, 41), B = random_matrix(4, 2, 42);
        const std::vector<cd> p = {{-1, 2}, {-1, -2}, {-1, 2}, {-1, -2}};
        const PlaceResult r = place(A, B, p);
        const Eigen::MatrixXd M = A - B * r.K;
        CHECK(pole_set_rel_error(poles(M), as_vector(p)) < 1e-8);
        CHECK(geometric_multiplicity(M, {-1, 2}) == 2);
        CHECK(r.eigvec_cond < 1e3);
    }
}

TEST_CASE("place (m > 1): robust eigenvectors are better conditioned than SB01BD's", "[place]") {
    // SB01BD (Varga's Schur method) assigns the poles without regard to the eigenvectors: the
    // "naive" reference. The robust sweeps must never do worse, and do much better on average.
    int cases = 0;
    double log_ratio = 0.0;
    for (Eigen::Index n = 3; n <= 8; ++n)
        for (Eigen::Index m = 2; m <= 3; ++m)
            for (int k = 0; k < 3; ++k) {
                const unsigned seed = static_cast<unsigned>(70000 + 100 * n + 10 * m + k);
                const Eigen::MatrixXd A = random_matrix(n, n, seed), B = random_matrix(n, m, seed + 1);
                const std::vector<cd> p = random_poles(n, k % static_cast<int>(n / 2 + 1), seed + 2);
                INFO("n = " << n << ", m = " << m << ", seed = " << seed);
                const PlaceResult r = place(A, B, p);
                const Sb01bd ref = sb01bd(A, B, p);
                REQUIRE(ref.info == 0);
                REQUIRE(ref.nap == n);
                const double c_place = eigvec_cond_of(A - B * r.K), c_ref = eigvec_cond_of(A - B * ref.K);
                CHECK(c_place == Approx(r.eigvec_cond).epsilon(1e-6));  // the reported number is real
                CHECK(r.eigvec_cond <= r.initial_eigvec_cond);
                CHECK(c_place <= c_ref);
                // Both achieve the poles (K differs: it is not unique for m > 1).
                CHECK(pole_set_rel_error(poles(A - B * r.K), as_vector(p)) < 1e-8);
                CHECK(pole_set_rel_error(poles(A - B * ref.K), as_vector(p)) < 1e-6);
                log_ratio += std::log10(c_place / c_ref);
                ++cases;
            }
    CHECK(log_ratio / cases < -0.5);  // on average over 3x better conditioned
}

TEST_CASE("place (m > 1): B of less than full column rank", "[place]") {
    const Eigen::MatrixXd A = random_matrix(4, 4, 51), b = random_matrix(4, 2, 52);
    Eigen::MatrixXd B(4, 3);
    B << b, b.col(0) + b.col(1);  // rank 2, null(B) = span [1, 1, -1]
    const Eigen::Vector3d v(1, 1, -1);
    SECTION("distinct poles: placed with the minimum-norm gain") {
        const std::vector<cd> p = {-1.0, -2.0, {-3, 1}, {-3, -1}};
        const PlaceResult r = place(A, B, p);
        CHECK(pole_set_rel_error(poles(A - B * r.K), as_vector(p)) < 1e-8);
        CHECK((v.transpose() * r.K).norm() < 1e-12 * r.K.norm());  // no gain wasted in null(B)
        CHECK(r.method == "knv0");
    }
    SECTION("a pole twice (= rank(B)) works, three times (< m but > rank(B)) does not") {
        const std::vector<cd> p2 = {-1.0, -1.0, -2.0, -3.0};
        const PlaceResult r = place(A, B, p2);
        CHECK(pole_set_rel_error(poles(A - B * r.K), as_vector(p2)) < 1e-8);
        check_throws<PoleError>([&] { place(A, B, {-1.0, -1.0, -1.0, -2.0}); }, "poles", "rank(B) = 2");
    }
    SECTION("rank(B) = 1 with m = 2 is the single-input problem") {
        const Eigen::MatrixXd b1 = random_matrix(4, 1, 53);
        Eigen::MatrixXd B1(4, 2);
        B1 << b1, -2.0 * b1;
        const std::vector<cd> p = {-1.0, -2.0, -3.0, -4.0};
        const PlaceResult r = place(A, B1, p);
        const PlaceResult single = place(A, b1, p);
        CHECK(r.method == "single-input");
        CHECK(rel_error(B1 * r.K, b1 * single.K) < 1e-10);
    }
}

// ---------------------------------------------------------------- SLICOT cross-check

TEST_CASE("place agrees with SLICOT SB01BD", "[place]") {
    SECTION("m = 1: the gain is unique, K agrees") {
        int cases = 0;
        for (Eigen::Index n = 2; n <= 7; ++n)
            for (unsigned seed = 1; seed <= 60 && cases < 5 * (n - 1); ++seed) {
                const unsigned s = 90000 + 100 * static_cast<unsigned>(n) + seed;
                const Eigen::MatrixXd A = random_matrix(n, n, s), B = random_matrix(n, 1, s + 1);
                const std::vector<cd> p = random_poles(n, static_cast<int>(seed % (n / 2 + 1)), s + 2);
                const Sb01bd ref = sb01bd(A, B, p);
                REQUIRE(ref.info == 0);
                REQUIRE(ref.nap == n);
                INFO("n = " << n << ", seed = " << s);  // kappa up to ~1e8: K is still accurate
                CHECK(rel_error(place(A, B, p).K, ref.K) < 1e-6);
                ++cases;
            }
        CHECK(cases == 30);
    }
    SECTION("m = 2, 3: both achieve the poles") {
        for (Eigen::Index n = 3; n <= 8; ++n)
            for (Eigen::Index m = 2; m <= 3; ++m) {
                const unsigned s = 95000 + 100 * static_cast<unsigned>(n) + 10 * static_cast<unsigned>(m);
                const Eigen::MatrixXd A = random_matrix(n, n, s), B = random_matrix(n, m, s + 1);
                const std::vector<cd> p = random_poles(n, static_cast<int>(n / 3), s + 2);
                const Sb01bd ref = sb01bd(A, B, p);
                REQUIRE(ref.info == 0);
                INFO("n = " << n << ", m = " << m);
                CHECK(pole_set_rel_error(poles(A - B * ref.K), as_vector(p)) < 1e-6);
                CHECK(pole_set_rel_error(poles(A - B * place(A, B, p).K), as_vector(p)) < 1e-8);
            }
    }
}

// ---------------------------------------------------------------- bad input

TEST_CASE("place rejects an empty pole list", "[place]") {
    check_throws<PoleError>([] { place(seesaw_A(), seesaw_B(), {}); }, "poles", "poles is empty; give n = 4 poles");
}

TEST_CASE("place rejects a pole count other than n", "[place]") {
    check_throws<PoleError>([] { place(seesaw_A(), seesaw_B(), {-1.0, -2.0, -3.0}); }, "poles",
                            "has 3 entries but A is 4x4; give n = 4 poles");
}

TEST_CASE("place rejects a pole set not closed under conjugation", "[place]") {
    SECTION("upper pole without partner") {
        check_throws<PoleError>([] { place(seesaw_A(), seesaw_B(), {-1.0, -2.0, {-3, 1}, {-3, -2}}); }, "poles",
                                "-3 + 1i is given but its conjugate -3 - 1i is not");
    }
    SECTION("lower pole without partner") {
        check_throws<PoleError>([] { place(seesaw_A(), seesaw_B(), {-1.0, -2.0, -3.0, {-4, -1}}); }, "poles",
                                "-4 - 1i is given but its conjugate -4 + 1i is not");
    }
}

TEST_CASE("place rejects a pole repeated more than rank(B) times", "[place]") {
    check_throws<PoleError>([] { place(seesaw_A(), seesaw_B(), {-2.0, -1.0, -2.0, -3.0}); }, "poles",
                            "pole -2 is repeated 2 times but rank(B) = 1");
}

TEST_CASE("place rejects an uncontrollable pair", "[place]") {
    const Eigen::MatrixXd A = (Eigen::MatrixXd(2, 2) << 1, 0, 0, 2).finished();
    const Eigen::MatrixXd B = (Eigen::MatrixXd(2, 1) << 1, 0).finished();
    check_throws<NotControllableError>([&] { place(A, B, {-1.0, -2.0}); }, "B", "mode at s = 2 is uncontrollable");
}

TEST_CASE("place rejects a NaN pole", "[place]") {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    check_throws<NonFiniteError>([&] { place(seesaw_A(), seesaw_B(), {-1.0, -2.0, {nan, 0.0}, -3.0}); }, "poles",
                                 "poles(3) is NaN");
}

TEST_CASE("place rejects NaN in A", "[place]") {
    Eigen::MatrixXd A = seesaw_A();
    A(2, 1) = std::numeric_limits<double>::quiet_NaN();
    check_throws<NonFiniteError>([&] { place(A, seesaw_B(), {-1.0, -2.0, -3.0, -4.0}); }, "A", "A(3, 2) is NaN");
}

TEST_CASE("place rejects a B with the wrong number of rows", "[place]") {
    check_throws<DimensionError>([] { place(seesaw_A(), Eigen::MatrixXd::Ones(3, 1), {-1.0, -2.0, -3.0, -4.0}); },
                                 "B", "B is 3x1 but must have 4 rows");
}
