#include <catch2/catch.hpp>

#include <cmath>

#include "core/control/errors.hpp"
#include "core/control/lqr.hpp"
#include "core/control/observer.hpp"
#include "support/seed_values.hpp"

using namespace fulcrum::core;
using fulcrum::test::scalar;
using fulcrum::test::pole_set_rel_error;
using fulcrum::test::rel_error;
using fulcrum::test::seed_values;
using fulcrum::test::to_matrix;
using Catch::Matchers::Contains;

namespace {
Eigen::MatrixXd seesaw_C() {
    Eigen::MatrixXd C = Eigen::MatrixXd::Zero(2, 4);  // both encoders: x_c and theta
    C(0, 0) = 1;
    C(1, 1) = 1;
    return C;
}
}  // namespace

TEST_CASE("luenberger places the seesaw observer poles from its two encoders", "[observer][seed]") {
    const auto A = to_matrix(seed_values()["seesaw"]["A"]);
    const std::vector<std::complex<double>> want = {-20, -25, {-15, 5}, {-15, -5}};
    const auto r = luenberger(A, seesaw_C(), want);
    REQUIRE(r.L.rows() == 4);
    REQUIRE(r.L.cols() == 2);
    Eigen::VectorXcd w(4);
    for (int i = 0; i < 4; ++i) w(i) = want[i];
    CHECK(pole_set_rel_error(r.poles, w) < 1e-8);
}

TEST_CASE("luenberger: an unobservable pair is refused, naming C", "[observer][errors]") {
    Eigen::MatrixXd A(2, 2), C(1, 2);
    A << 1, 0, 0, 2;
    C << 1, 0;  // the mode at 2 is invisible
    try {
        luenberger(A, C, {-1, -2});
        FAIL("no error");
    } catch (const NotControllableError& e) {
        CHECK(e.field() == "C");
        CHECK_THAT(e.what(), Contains("not observable"));
    }
}

TEST_CASE("lqe: scalar Kalman filter matches the closed-form Riccati root", "[observer]") {
    // x' = a x + w, y = x + v: 2 a P - P^2 / r + q = 0, P = r (a + sqrt(a^2 + q / r)), L = P / r.
    const double a = 0.5, q = 2.0, r = 0.1;
    const double P = r * (a + std::sqrt(a * a + q / r));
    const auto k = lqe(scalar(a), Eigen::MatrixXd(), scalar(1), scalar(q), scalar(r));
    CHECK(k.P(0, 0) == Approx(P).epsilon(1e-12));
    CHECK(k.L(0, 0) == Approx(P / r).epsilon(1e-12));
    CHECK(k.poles(0).real() == Approx(a - P / r).epsilon(1e-12));
}

TEST_CASE("lqe is the dual of lqr: L = K' for (A', C', G Qn G', Rn)", "[observer][seed]") {
    const auto A = to_matrix(seed_values()["seesaw"]["A"]);
    const Eigen::MatrixXd C = seesaw_C();
    Eigen::MatrixXd G = Eigen::MatrixXd::Zero(4, 1);
    G(2, 0) = 1;
    G(3, 0) = 0.5;
    const Eigen::MatrixXd Qn = scalar(4.0), Rn = Eigen::Vector2d(1e-4, 2e-6).asDiagonal();
    const auto k = lqe(A, G, C, Qn, Rn);
    const auto d = lqr(A.transpose(), C.transpose(), G * Qn * G.transpose(), Rn);
    CHECK(rel_error(k.L, d.K.transpose()) < 1e-12);
    for (Eigen::Index i = 0; i < k.poles.size(); ++i) CHECK(k.poles(i).real() < 0);
}

TEST_CASE("dlqe: scalar filter and predictor forms match the closed form", "[observer]") {
    // x[k+1] = a x + w, y = x + v. Prior P: P = a^2 P r / (P + r) + q.
    // Filter gain M = P / (P + r), posterior Z = P r / (P + r), predictor gain L = a M.
    const double a = 0.95, q = 0.01, r = 0.04;
    // P^2 + P (r - a^2 r - q) - q r = 0
    const double c1 = r - a * a * r - q;
    const double P = (-c1 + std::sqrt(c1 * c1 + 4 * q * r)) / 2;
    const auto k = dlqe(scalar(a), Eigen::MatrixXd(), scalar(1), scalar(q), scalar(r));
    CHECK(k.P_prior(0, 0) == Approx(P).epsilon(1e-12));
    CHECK(k.M_filter(0, 0) == Approx(P / (P + r)).epsilon(1e-12));
    CHECK(k.Z_posterior(0, 0) == Approx(P * r / (P + r)).epsilon(1e-12));
    CHECK(k.L_predictor(0, 0) == Approx(a * P / (P + r)).epsilon(1e-12));
    CHECK(std::abs(k.poles(0)) < 1);
}

TEST_CASE("dlqe on the Arduino pendulum's ZOH model: the filter covariance update holds", "[observer][seed]") {
    const auto& d = seed_values()["furuta"]["c2d_zoh_Ts_0.001"];
    const auto A = to_matrix(d["Ad"]);
    Eigen::MatrixXd C = Eigen::MatrixXd::Zero(2, 4);
    C(0, 0) = 1;
    C(1, 1) = 1;
    const Eigen::MatrixXd Qn = 1e-6 * Eigen::MatrixXd::Identity(4, 4);
    const Eigen::MatrixXd Rn = std::pow(2 * M_PI / 16384, 2) / 12 * Eigen::MatrixXd::Identity(2, 2);  // 14-bit
    const auto k = dlqe(A, Eigen::MatrixXd(), C, Qn, Rn);
    // Prior of the next step from the posterior: P = A Z A' + Qn (the Riccati fixed point).
    CHECK(rel_error(A * k.Z_posterior * A.transpose() + Qn, k.P_prior) < 1e-9);
    CHECK(rel_error(k.L_predictor, A * k.M_filter) < 1e-9);
}

TEST_CASE("lqe errors: bad noise covariances name their field", "[observer][errors]") {
    Eigen::MatrixXd A(2, 2), C(1, 2);
    A << 0, 1, 0, 0;
    C << 1, 0;
    try {
        lqe(A, Eigen::MatrixXd(), C, Eigen::MatrixXd::Identity(2, 2), scalar(0));
        FAIL("no error");
    } catch (const WeightError& e) {
        CHECK(e.field() == "Rn");
    }
    CHECK_THROWS_AS(lqe(A, Eigen::MatrixXd(), C, -Eigen::MatrixXd::Identity(2, 2), scalar(1)), WeightError);
    CHECK_THROWS_AS(lqe(A, Eigen::MatrixXd(), Eigen::MatrixXd::Identity(3, 3), Eigen::MatrixXd::Identity(2, 2),
                        scalar(1)),
                    DimensionError);
    Eigen::MatrixXd Cbad(1, 2);
    Cbad << 0, 1;  // position unobservable, and the double integrator's mode at 0 is not stable
    CHECK_THROWS_AS(dlqe(Eigen::Matrix2d::Identity() + 0.01 * A, Eigen::MatrixXd(), Cbad,
                         Eigen::MatrixXd::Identity(2, 2), scalar(1)),
                    NotDetectableError);
}
