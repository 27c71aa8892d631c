#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <map>

#include "core/control/analysis.hpp"
#include "core/control/errors.hpp"
#include "core/control/riccati.hpp"
#include "support/seed_values.hpp"

using namespace fulcrum::core;
using fulcrum::test::mat;
using fulcrum::test::random_matrix;
using fulcrum::test::rel_error;
using Catch::Matchers::Contains;

namespace {
// Random problem whose (A, B) is stabilizable with probability one; Q = C'C + eps I and
// R = D'D + I keep the weights definite. A is shifted so some modes are unstable.
struct RandomProblem {
    Eigen::MatrixXd A, B, Q, R;
};
RandomProblem random_problem(int n, int m, unsigned seed, bool discrete) {
    RandomProblem p;
    p.A = random_matrix(n, n, seed);
    if (discrete) p.A /= std::sqrt(static_cast<double>(n));  // spectral radius near 1: some modes outside
    p.B = random_matrix(n, m, seed + 1000);
    const Eigen::MatrixXd C = random_matrix(n, n, seed + 2000);
    p.Q = C.transpose() * C + 1e-3 * Eigen::MatrixXd::Identity(n, n);
    const Eigen::MatrixXd D = random_matrix(m, m, seed + 3000);
    p.R = D.transpose() * D + Eigen::MatrixXd::Identity(m, m);
    return p;
}
}  // namespace

TEST_CASE("care: double integrator with Q = I, R = 1 has S = [sqrt3 1 / 1 sqrt3]", "[riccati]") {
    const auto A = mat({{0, 1}, {0, 0}});
    const auto B = mat({{0}, {1}});
    const auto r = care(A, B, Eigen::MatrixXd::Identity(2, 2), mat({{1}}));
    const double s3 = std::sqrt(3.0);
    CHECK(rel_error(r.S, mat({{s3, 1}, {1, s3}})) < 1e-12);
    CHECK(rel_error(r.K, mat({{1, s3}})) < 1e-12);
    CHECK(r.residual < 1e-14);
    CHECK(r.method == "sign");
    const auto schur = care_schur(A, B, Eigen::MatrixXd::Identity(2, 2), mat({{1}}));
    CHECK(rel_error(schur.S, mat({{s3, 1}, {1, s3}})) < 1e-12);
}

TEST_CASE("dare: scalar case matches the closed-form root", "[riccati]") {
    const double a = 1.2, b = 0.5, q = 2.0, rr = 0.7;
    // b^2 S^2 + (r - a^2 r - q b^2) S - q r = 0, positive root.
    const double c1 = rr - a * a * rr - q * b * b;
    const double S = (-c1 + std::sqrt(c1 * c1 + 4 * b * b * q * rr)) / (2 * b * b);
    const auto r = dare(mat({{a}}), mat({{b}}), mat({{q}}), mat({{rr}}));
    CHECK(std::abs(r.S(0, 0) - S) < 1e-12 * S);
    CHECK(std::abs(r.K(0, 0) - b * S * a / (rr + b * b * S)) < 1e-12);
    CHECK(std::abs(r.closed_loop_poles(0)) < 1.0);
}

TEST_CASE("care and dare with a cross term N equal the problem with N folded in", "[riccati]") {
    // u = v - R^-1 N' x turns the cost with N into one without: (A - B R^-1 N', Q - N R^-1 N').
    const auto A = random_matrix(4, 4, 7), B = random_matrix(4, 2, 8);
    Eigen::MatrixXd Q = random_matrix(4, 4, 9);
    Q = Q.transpose() * Q + Eigen::MatrixXd::Identity(4, 4);
    const Eigen::MatrixXd R = 2 * Eigen::MatrixXd::Identity(2, 2);
    const Eigen::MatrixXd N = 0.1 * random_matrix(4, 2, 10);
    const Eigen::MatrixXd Ar = A - B * R.inverse() * N.transpose();
    const Eigen::MatrixXd Qr = Q - N * R.inverse() * N.transpose();
    const auto with_n = care(A, B, Q, R, N);
    const auto folded = care(Ar, B, Qr, R);
    CHECK(rel_error(with_n.S, folded.S) < 1e-10);
    CHECK(rel_error(with_n.K, folded.K + R.inverse() * N.transpose()) < 1e-10);
    CHECK(care_residual(A, B, Q, R, N, with_n.S) < 1e-12);
    const auto d = dare(A / 3, B, Q, R, N);
    CHECK(dare_residual(A / 3, B, Q, R, N, d.S) < 1e-12);
    CHECK(rel_error(d.S, dare_slicot(A / 3, B, Q, R, N).S) < 1e-9);
}

TEST_CASE("random systems n <= 10, m = 1..3: CARE and DARE residuals below 1e-9 and SLICOT agrees", "[riccati]") {
    double worst_care = 0, worst_dare = 0, worst_vs_slicot = 0, worst_schur = 0;
    std::map<std::string, int> methods;
    int count = 0;
    for (int n = 1; n <= 10; ++n)
        for (int m = 1; m <= 3; ++m)
            for (unsigned rep = 0; rep < 3; ++rep) {
                const unsigned seed = 100 * n + 10 * m + rep;
                const auto c = random_problem(n, m, seed, false);
                const auto rc = care(c.A, c.B, c.Q, c.R);
                REQUIRE(rc.residual < 1e-9);
                REQUIRE(care_residual(c.A, c.B, c.Q, c.R, Eigen::MatrixXd(), rc.S) == Approx(rc.residual).margin(1e-15));
                for (Eigen::Index i = 0; i < rc.closed_loop_poles.size(); ++i)
                    REQUIRE(rc.closed_loop_poles(i).real() < 0);
                worst_care = std::max(worst_care, rc.residual);
                worst_vs_slicot = std::max(worst_vs_slicot, rel_error(rc.S, care_slicot(c.A, c.B, c.Q, c.R).S));
                const auto rs = care_schur(c.A, c.B, c.Q, c.R);
                worst_schur = std::max(worst_schur, rs.residual);
                worst_vs_slicot = std::max(worst_vs_slicot, rel_error(rs.S, care_slicot(c.A, c.B, c.Q, c.R).S));
                ++methods[rc.method];

                const auto d = random_problem(n, m, seed, true);
                const auto rd = dare(d.A, d.B, d.Q, d.R);
                REQUIRE(rd.residual < 1e-9);
                for (Eigen::Index i = 0; i < rd.closed_loop_poles.size(); ++i)
                    REQUIRE(std::abs(rd.closed_loop_poles(i)) < 1);
                worst_dare = std::max(worst_dare, rd.residual);
                worst_vs_slicot = std::max(worst_vs_slicot, rel_error(rd.S, dare_slicot(d.A, d.B, d.Q, d.R).S));
                ++count;
            }
    INFO("cases " << count << ", worst CARE residual " << worst_care << " (Schur alone " << worst_schur
                  << "), worst DARE residual " << worst_dare << ", worst |S - S_slicot| " << worst_vs_slicot
                  << ", CARE by sign " << methods["sign"] << ", schur " << methods["schur"] << ", slicot "
                  << methods["slicot-sb02od"]);
    CHECK(worst_care < 1e-9);
    CHECK(worst_dare < 1e-9);
    CHECK(worst_schur < 1e-9);
    CHECK(worst_vs_slicot < 1e-7);
    WARN("random Riccati: " << count << " cases, worst CARE residual " << worst_care << ", Schur " << worst_schur
                            << ", DARE " << worst_dare << ", worst |S - S_slicot|/|S| " << worst_vs_slicot
                            << "; CARE methods used: sign " << methods["sign"] << ", schur " << methods["schur"]
                            << ", slicot " << methods["slicot-sb02od"]);
}

TEST_CASE("dare handles a singular A (a pure delay)", "[riccati]") {
    const auto A = mat({{0, 1}, {0, 0}});  // x1[k+1] = x2[k], x2[k+1] = 0: nilpotent, singular
    const auto B = mat({{0}, {1}});
    const auto r = dare(A, B, Eigen::MatrixXd::Identity(2, 2), mat({{1}}));
    CHECK(r.residual < 1e-14);
    // Every state dies in two steps without control, so the optimum is u = 0 and S = Q + A'A... :
    // S = diag(1, 2) (the cost of x2 is its own plus x1's next step), K = 0.
    CHECK(rel_error(r.S, mat({{1, 0}, {0, 2}})) < 1e-12);
    CHECK(r.K.cwiseAbs().maxCoeff() < 1e-12);
}

TEST_CASE("care errors: (A, B) not stabilizable names the uncontrollable mode", "[riccati][errors]") {
    const auto A = mat({{1, 0}, {0, -1}});
    const auto B = mat({{0}, {1}});
    try {
        care(A, B, Eigen::MatrixXd::Identity(2, 2), mat({{1}}));
        FAIL("no error");
    } catch (const NotStabilizableError& e) {
        CHECK(e.field() == "B");
        CHECK_THAT(e.what(), Contains("(A, B) is not stabilizable") && Contains("s = 1"));
    }
    CHECK_THROWS_AS(dare(mat({{2, 0}, {0, 0.5}}), B, Eigen::MatrixXd::Identity(2, 2), mat({{1}})),
                    NotStabilizableError);
}

TEST_CASE("care errors: (Q, A) not detectable names the unobservable mode", "[riccati][errors]") {
    const auto A = mat({{2, 0}, {0, -1}});
    const auto B = mat({{1}, {1}});
    try {
        care(A, B, mat({{0, 0}, {0, 1}}), mat({{1}}));
        FAIL("no error");
    } catch (const NotDetectableError& e) {
        CHECK(e.field() == "Q");
        CHECK_THAT(e.what(), Contains("(Q, A) is not detectable") && Contains("s = 2"));
    }
    CHECK_THROWS_AS(dare(mat({{2, 0}, {0, 0.5}}), B, mat({{0, 0}, {0, 1}}), mat({{1}})), NotDetectableError);
}

TEST_CASE("care errors: Q not symmetric, Q not positive semidefinite", "[riccati][errors]") {
    const auto A = mat({{0, 1}, {0, 0}});
    const auto B = mat({{0}, {1}});
    try {
        care(A, B, mat({{1, 1}, {0, 1}}), mat({{1}}));
        FAIL("no error");
    } catch (const WeightError& e) {
        CHECK(e.field() == "Q");
        CHECK_THAT(e.what(), Contains("symmetric"));
    }
    try {
        care(A, B, mat({{1, 0}, {0, -1}}), mat({{1}}));
        FAIL("no error");
    } catch (const WeightError& e) {
        CHECK(e.field() == "Q");
        CHECK_THAT(e.what(), Contains("positive semidefinite") && Contains("-1"));
    }
}

TEST_CASE("care errors: R not symmetric positive definite", "[riccati][errors]") {
    const auto A = mat({{0, 1}, {0, 0}});
    const auto B = mat({{0, 1}, {1, 0}});
    const Eigen::MatrixXd Q = Eigen::MatrixXd::Identity(2, 2);
    for (const auto& R : {mat({{0, 0}, {0, 1}}), mat({{-1, 0}, {0, 1}})}) {
        try {
            care(A, B, Q, R);
            FAIL("no error");
        } catch (const WeightError& e) {
            CHECK(e.field() == "R");
            CHECK_THAT(e.what(), Contains("positive definite"));
        }
    }
    try {
        care(A, B, Q, mat({{1, 0.5}, {0, 1}}));
        FAIL("no error");
    } catch (const WeightError& e) {
        CHECK(e.field() == "R");
        CHECK_THAT(e.what(), Contains("symmetric"));
    }
}

TEST_CASE("care errors: Hamiltonian eigenvalues on the imaginary axis", "[riccati][errors]") {
    // An undamped oscillator that Q does not weight: H has eigenvalues at +-i.
    const auto A = mat({{0, 1}, {-1, 0}});
    const auto B = mat({{0}, {1}});
    try {
        care(A, B, Eigen::MatrixXd::Zero(2, 2), mat({{1}}));
        FAIL("no error");
    } catch (const RiccatiError& e) {
        CHECK_THAT(e.what(), Contains("imaginary axis") && Contains("s = "));
    }
    // Discrete twin: a rotation (|z| = 1) with Q = 0.
    const double c = std::cos(0.3), s = std::sin(0.3);
    try {
        dare(mat({{c, -s}, {s, c}}), B, Eigen::MatrixXd::Zero(2, 2), mat({{1}}));
        FAIL("no error");
    } catch (const RiccatiError& e) {
        CHECK_THAT(e.what(), Contains("unit circle"));
    }
}

TEST_CASE("care errors: wrong shapes and non-finite numbers name the field", "[riccati][errors]") {
    const auto A = mat({{0, 1}, {0, 0}});
    const auto B = mat({{0}, {1}});
    const Eigen::MatrixXd Q = Eigen::MatrixXd::Identity(2, 2);
    const auto R = mat({{1}});
    auto field_of = [](auto&& f) {
        try {
            f();
        } catch (const Error& e) {
            return e.field();
        }
        return std::string("<no error>");
    };
    CHECK(field_of([&] { care(mat({{0, 1, 2}, {0, 0, 1}}), B, Q, R); }) == "A");
    CHECK(field_of([&] { care(A, mat({{0}, {1}, {2}}), Q, R); }) == "B");
    CHECK(field_of([&] { care(A, B, Eigen::MatrixXd::Identity(3, 3), R); }) == "Q");
    CHECK(field_of([&] { care(A, B, Q, Eigen::MatrixXd::Identity(2, 2)); }) == "R");
    CHECK(field_of([&] { care(A, B, Q, R, mat({{1, 2}})); }) == "N");
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double inf = std::numeric_limits<double>::infinity();
    CHECK_THROWS_AS(care(mat({{0, nan}, {0, 0}}), B, Q, R), NonFiniteError);
    CHECK(field_of([&] { care(mat({{0, nan}, {0, 0}}), B, Q, R); }) == "A");
    CHECK(field_of([&] { care(A, mat({{inf}, {1}}), Q, R); }) == "B");
    CHECK(field_of([&] { care(A, B, mat({{nan, 0}, {0, 1}}), R); }) == "Q");
    CHECK(field_of([&] { care(A, B, Q, mat({{inf}})); }) == "R");
}

TEST_CASE("care errors: a cross term N that makes the cost indefinite", "[riccati][errors]") {
    const auto A = mat({{0, 1}, {0, 0}});
    const auto B = mat({{0}, {1}});
    try {
        care(A, B, Eigen::MatrixXd::Identity(2, 2), mat({{1}}), mat({{2}, {0}}));
        FAIL("no error");
    } catch (const WeightError& e) {
        CHECK(e.field() == "N");
        CHECK_THAT(e.what(), Contains("Q - N R^-1 N'"));
    }
}
