#include <catch2/catch.hpp>

#include <cmath>
#include <limits>

#include "core/control/analysis.hpp"
#include "core/control/errors.hpp"
#include "support/seed_values.hpp"

using namespace fulcrum::core;
using fulcrum::test::pole_set_rel_error;
using fulcrum::test::seed_values;
using fulcrum::test::to_matrix;
using fulcrum::test::to_poles;
using Catch::Matchers::Contains;

TEST_CASE("seesaw open-loop poles match the seed (with the -13.7529 erratum)", "[analysis][seed]") {
    const auto& s = seed_values()["seesaw"];
    const auto p = poles(to_matrix(s["A"]));
    CHECK(pole_set_rel_error(p, to_poles(s["open_loop_poles"])) < 1e-8);
    // Sorted by real part: the fast real pole first, the unstable one last.
    CHECK(p(0).real() == Approx(-13.75288522).epsilon(1e-8));
    CHECK(p(3).real() == Approx(3.142221332).epsilon(1e-8));
}

TEST_CASE("furuta open-loop poles match the seed", "[analysis][seed]") {
    const auto& f = seed_values()["furuta"];
    CHECK(pole_set_rel_error(poles(to_matrix(f["A"])), to_poles(f["open_loop_poles"])) < 1e-8);
}

TEST_CASE("ctrb and obsv stack the Krylov blocks, the seed plants are controllable", "[analysis][seed]") {
    const auto& s = seed_values()["seesaw"];
    const auto A = to_matrix(s["A"]), B = to_matrix(s["B"]);
    const auto Co = ctrb(A, B);
    REQUIRE(Co.rows() == 4);
    REQUIRE(Co.cols() == 4);
    CHECK((Co.col(2) - A * A * B).norm() < 1e-12 * Co.norm());
    CHECK(rank(Co) == 4);
    CHECK(is_controllable(A, B));
    Eigen::MatrixXd C = Eigen::MatrixXd::Zero(1, 4);
    C(0, 1) = 1;  // tilt encoder only
    const auto Ob = obsv(A, C);
    REQUIRE(Ob.rows() == 4);
    CHECK((Ob.row(3) - C * A * A * A).norm() < 1e-12 * Ob.norm());
    const auto& f = seed_values()["furuta"];
    CHECK(is_controllable(to_matrix(f["A"]), to_matrix(f["B"])));
}

TEST_CASE("rank uses an SVD tolerance", "[analysis]") {
    Eigen::MatrixXd M(3, 3);
    M << 1, 2, 3, 4, 5, 6, 7, 8, 9;  // rank 2
    CHECK(rank(M) == 2);
    CHECK(rank(Eigen::MatrixXd::Identity(3, 3)) == 3);
    CHECK(rank(Eigen::MatrixXd::Identity(3, 3) * 1e-20) == 3);  // relative to sigma_max
    Eigen::MatrixXd N = Eigen::MatrixXd::Identity(2, 2);
    N(1, 1) = 1e-9;
    CHECK(rank(N) == 2);
    CHECK(rank(N, 1e-6) == 1);
}

TEST_CASE("PBH names the uncontrollable and unobservable modes", "[analysis]") {
    Eigen::MatrixXd A(3, 3), B(3, 1), C(1, 3);
    A << -1, 0, 0, 0, 2, 0, 0, 0, -3;
    B << 1, 0, 1;  // mode at 2 unreachable
    C << 1, 1, 0;  // mode at -3 invisible
    const auto u = uncontrollable_modes(A, B);
    REQUIRE(u.size() == 1);
    CHECK(u[0].real() == Approx(2.0));
    const auto o = unobservable_modes(A, C);
    REQUIRE(o.size() == 1);
    CHECK(o[0].real() == Approx(-3.0));
    CHECK_FALSE(is_controllable(A, B));
    CHECK_FALSE(is_stabilizable(A, B));
    CHECK_FALSE(is_observable(A, C));
    CHECK(is_detectable(A, C));  // -3 is stable
    try {
        require_stabilizable(A, B, false);
        FAIL("no error");
    } catch (const NotStabilizableError& e) {
        CHECK(e.field() == "B");
        CHECK_THAT(e.what(), Contains("(A, B) is not stabilizable: mode at s = 2 is uncontrollable"));
    }
    try {
        require_controllable(A, B);
        FAIL("no error");
    } catch (const NotControllableError& e) {
        CHECK_THAT(e.what(), Contains("s = 2"));
    }
}

TEST_CASE("PBH finds an uncontrollable complex pair and names it", "[analysis]") {
    // Oscillator at +-2i in states 1-2, decoupled from the input on state 3.
    Eigen::MatrixXd A = Eigen::MatrixXd::Zero(3, 3), B(3, 1);
    A(0, 1) = 2;
    A(1, 0) = -2;
    A(2, 2) = -1;
    B << 0, 0, 1;
    const auto u = uncontrollable_modes(A, B);
    REQUIRE(u.size() == 2);
    CHECK(std::abs(u[0].imag()) == Approx(2.0));
    CHECK(std::abs(u[0] - std::conj(u[1])) < 1e-12);
    CHECK_FALSE(is_stabilizable(A, B));  // on the imaginary axis: not stable
    try {
        require_stabilizable(A, B, false);
        FAIL("no error");
    } catch (const NotStabilizableError& e) {
        CHECK_THAT(e.what(), Contains("2i"));
    }
}

TEST_CASE("stabilizability for discrete models uses the unit circle", "[analysis]") {
    Eigen::MatrixXd A(2, 2), B(2, 1);
    A << 0.5, 0, 0, 1.5;
    B << 0, 1;  // z = 0.5 unreachable but inside the unit circle
    CHECK(is_stabilizable(A, B, true));
    A(0, 0) = 1.2;
    CHECK_FALSE(is_stabilizable(A, B, true));
    try {
        require_stabilizable(A, B, true);
        FAIL("no error");
    } catch (const NotStabilizableError& e) {
        CHECK_THAT(e.what(), Contains("z = 1.2"));
    }
}

TEST_CASE("analysis errors: shapes and non-finite entries", "[analysis][errors]") {
    Eigen::MatrixXd A(2, 3);
    A.setZero();
    CHECK_THROWS_AS(poles(A), DimensionError);
    CHECK_THROWS_AS(ctrb(Eigen::MatrixXd::Identity(2, 2), Eigen::MatrixXd::Ones(3, 1)), DimensionError);
    Eigen::MatrixXd An = Eigen::MatrixXd::Identity(2, 2);
    An(0, 1) = std::numeric_limits<double>::quiet_NaN();
    try {
        poles(An);
        FAIL("no error");
    } catch (const NonFiniteError& e) {
        CHECK(e.field() == "A");
        CHECK_THAT(e.what(), Contains("A(1, 2) is NaN"));
    }
    CHECK_THROWS_AS(unobservable_modes(Eigen::MatrixXd::Identity(2, 2), Eigen::MatrixXd::Ones(1, 3)), DimensionError);
}
