#include <catch2/catch.hpp>

#include <cmath>

#include "core/control/discretize.hpp"
#include "core/runtime/estimator.hpp"
#include "support/seed_values.hpp"

using namespace fulcrum::core;

TEST_CASE("finite differences give the exact slope of a ramp (seed 001 Listing 3.5)", "[estimator]") {
    auto e = make_finite_difference(4, {0, 1}, {2, 3}, 1e-3);
    e->reset(Eigen::Vector2d(0, 0));
    Eigen::VectorXd x;
    for (int k = 1; k <= 10; ++k) x = e->update(Eigen::Vector2d(0.002 * k, -0.5e-3 * k), Eigen::VectorXd::Zero(1));
    CHECK(x(0) == Approx(0.02));
    CHECK(x(2) == Approx(2.0));
    CHECK(x(3) == Approx(-0.5));
    CHECK(e->kind() == "finite_difference");
}

TEST_CASE("the high-pass estimator tracks a ramp's slope after its transient (seed 003 eq. 33)", "[estimator]") {
    auto e = make_high_pass(4, {0, 1}, {2, 3}, 1e-3, 50.0);
    e->reset(Eigen::Vector2d(0, 0));
    Eigen::VectorXd x;
    for (int k = 1; k <= 1000; ++k) x = e->update(Eigen::Vector2d(0.5e-3 * k, 0), Eigen::VectorXd::Zero(1));
    CHECK(x(2) == Approx(0.5).epsilon(1e-6));  // 1 s = 50 time constants
}

TEST_CASE("Luenberger and Kalman current observers converge on the seesaw's linear model", "[estimator]") {
    const auto& s = fulcrum::test::seed_values()["seesaw"];
    Eigen::MatrixXd C = Eigen::MatrixXd::Zero(2, 4);
    C(0, 0) = 1;
    C(1, 1) = 1;
    const StateSpace model(fulcrum::test::to_matrix(s["A"]), fulcrum::test::to_matrix(s["B"]), C);
    const double dt = 1e-3;
    const StateSpace d = c2d(model, dt);
    const Eigen::VectorXd zero4 = Eigen::VectorXd::Zero(4), u0 = Eigen::VectorXd::Zero(1);
    auto lu = make_luenberger(model, zero4, u0, dt, {-20, -22, -24, -26});
    // Process noise on the velocities (unknown forces), exact-ish position measurements.
    const Eigen::MatrixXd Qn = Eigen::Vector4d(1e-12, 1e-12, 1e-4, 1e-4).asDiagonal();
    auto ka = make_kalman(model, zero4, u0, dt, Qn, 1e-10 * Eigen::MatrixXd::Identity(2, 2));
    // The true plant starts moving; the observers start at rest on the first measurement.
    Eigen::VectorXd x(4);
    x << 0.01, 0.02, 0.1, -0.05;
    lu->reset(C * x);
    ka->reset(C * x);
    Eigen::VectorXd u(1);
    for (int k = 0; k < 1000; ++k) {
        u(0) = 0.5 * std::sin(0.01 * k);
        x = d.A * x + d.B * u;
        lu->update(C * x, u);
        ka->update(C * x, u);
    }
    const Eigen::VectorXd xl = lu->update(C * (d.A * x + d.B * u), u);
    const Eigen::VectorXd xk = ka->update(C * (d.A * x + d.B * u), u);
    const Eigen::VectorXd truth = d.A * x + d.B * u;
    CHECK((xl - truth).norm() < 1e-6 * truth.norm());
    CHECK((xk - truth).norm() < 1e-6 * truth.norm());
}
