#include <catch2/catch.hpp>

#include <cmath>

#include "support/plant_steps.hpp"
#include "core/control/errors.hpp"
#include "core/plants/furuta.hpp"
#include "support/seed_values.hpp"

using namespace fulcrum::core;
using fulcrum::test::rel_error;
using fulcrum::test::seed_values;
using fulcrum::test::to_matrix;
using Catch::Matchers::Contains;

using fulcrum::test::u1;

namespace {
double volts(const Furuta& f, double u) { return f.actuate(u1(u))(0); }
}  // namespace

TEST_CASE("furuta: upright linearization reproduces seed 001 Listing 3.2", "[furuta]") {
    const Furuta f;
    const auto& ref = seed_values()["furuta"];
    const StateSpace lin = f.linearize(f.operating_point("upright"), u1(0.0));
    CHECK(rel_error(lin.A, to_matrix(ref["A"])) < 1e-9);
    CHECK(rel_error(lin.B, to_matrix(ref["B"])) < 1e-9);
    const Eigen::MatrixXd Aref = to_matrix(ref["A"]);
    for (Eigen::Index i = 0; i < 4; ++i)
        for (Eigen::Index j = 0; j < 4; ++j) {
            INFO("A(" << i << ", " << j << ")");
            if (Aref(i, j) == 0.0) CHECK(lin.A(i, j) == 0.0);
            else CHECK(std::abs(lin.A(i, j) / Aref(i, j) - 1.0) < 1e-9);
        }
    // Listing 3.2's closed form, with its denominator J_p J_eq + M_p l_p^2 J_eq + J_p M_p r^2.
    const double Mp = 0.027, lp = 0.153, r = 0.0826, Jeq = 1.23e-4, Jp = 1.1e-4, Rm = 3.3, Kt = 0.02797, g = 9.81;
    const double denom = Jp * Jeq + Mp * lp * lp * Jeq + Jp * Mp * r * r;
    CHECK(lin.A(2, 1) == Approx(Mp * Mp * lp * lp * r * g / denom).epsilon(1e-13));
    CHECK(lin.A(3, 1) == Approx(Mp * lp * g * (Jeq + Mp * r * r) / denom).epsilon(1e-13));
    CHECK(lin.B(2, 0) == Approx((Jp + Mp * lp * lp) * Kt / (Rm * denom)).epsilon(1e-13));
    CHECK(lin.B(3, 0) == Approx(Mp * lp * r * Kt / (Rm * denom)).epsilon(1e-13));
    CHECK(lin.C.rows() == 2);
    CHECK(lin.D.isZero(0.0));
}

TEST_CASE("furuta: exact Jacobians agree with central differences of derivatives()", "[furuta]") {
    Furuta f;
    f.set_parameter("B_eq", 1e-4);  // every term active
    f.set_parameter("B_p", 2e-5);
    const Eigen::MatrixXd r = fulcrum::test::random_matrix(5, 1, 31);
    Eigen::VectorXd x(4);
    x << 2.0 * r(0), 2.5 * r(1), 5.0 * r(2), 8.0 * r(3);
    const double u = 4.0 * r(4);
    const StateSpace lin = f.linearize(x, u1(u));
    Eigen::MatrixXd A(4, 4);
    for (int j = 0; j < 4; ++j) {
        const double h = 1e-6 * std::max(1.0, std::abs(x(j)));
        Eigen::VectorXd xp = x, xm = x;
        xp(j) += h;
        xm(j) -= h;
        A.col(j) = (f.derivatives(xp, u1(u)) - f.derivatives(xm, u1(u))) / (2.0 * h);
    }
    const Eigen::MatrixXd B = (f.derivatives(x, u1(u + 1e-6)) - f.derivatives(x, u1(u - 1e-6))) / 2e-6;
    CHECK(rel_error(lin.A, A) < 1e-7);
    CHECK(rel_error(lin.B, B) < 1e-7);
}

TEST_CASE("furuta: the PWM path of Listing 3.6", "[furuta]") {
    Furuta f;
    const double lsb = 12.0 / 255.0;
    // 3.0 V -> 3 * 255 / 12 = 63.75 -> 64 counts -> 3.0118 V.
    CHECK(volts(f, 3.0) == Approx(64 * lsb).epsilon(1e-15));
    CHECK(volts(f, -3.0) == Approx(-64 * lsb).epsilon(1e-15));
    CHECK(volts(f, 0.0) == 0.0);
    // 8-bit steps: every output is a whole number of counts, and the counts step by one.
    for (double u = 0.013; u < 12.0; u += 0.377) {
        const double counts = volts(f, u) / lsb;
        CHECK(std::abs(counts - std::round(counts)) < 1e-9);
        CHECK(std::abs(volts(f, u) - u) <= 0.5 * lsb + 1e-12);
        CHECK(volts(f, -u) == -volts(f, u));
    }
    CHECK(volts(f, 1.0 * lsb) == Approx(lsb));
    CHECK(volts(f, 1.4 * lsb) == Approx(lsb));
    CHECK(volts(f, 1.6 * lsb) == Approx(2 * lsb));
    CHECK(volts(f, 30.0) == 12.0);  // full duty
    CHECK(volts(f, -30.0) == -12.0);

    // Minimum offset: small commands get the offset's duty, in their direction; zero goes to the
    // listing's else-branch (the "negative" side).
    f.set_parameter("pwm_min_offset", 30);
    CHECK(volts(f, 0.4) == Approx(30 * lsb));
    CHECK(volts(f, -0.4) == Approx(-30 * lsb));
    CHECK(volts(f, 0.0) == Approx(-30 * lsb));
    CHECK(volts(f, 5.0) == Approx(106 * lsb));  // 106.25 -> 106, above the offset
    f.set_parameter("pwm_min_offset", 0);

    // Arduino's integer map(): whole volts only.
    f.set_parameter("pwm_integer_map", 1);
    CHECK(volts(f, 3.0) == Approx(63 * lsb));
    CHECK(volts(f, 3.9) == Approx(63 * lsb));
    CHECK(volts(f, 11.9) == Approx(233 * lsb));
    CHECK(volts(f, 0.9) == 0.0);

    CHECK_THROWS_AS(f.set_parameter("pwm_min_offset", 300), ValueError);
    CHECK_THROWS_AS(f.set_parameter("pwm_min_offset", 2.5), ValueError);
    CHECK_THROWS_AS(f.set_parameter("pwm_integer_map", 0.5), ValueError);
}

TEST_CASE("furuta: sensors, operating points and parameters", "[furuta]") {
    Furuta f;
    CHECK(f.quantization_steps()(0) == 2.0 * M_PI / 16384.0);
    CHECK(f.quantization_steps()(1) == 2.0 * M_PI / 16384.0);
    CHECK(f.default_saturation_v() == 12.0);
    CHECK(f.operating_points() == std::vector<std::string>{"upright", "downright"});
    CHECK(f.derivatives(f.operating_point("downright"), u1(0.0)).norm() < 1e-12);
    // Doubling the pendulum mass: Listing 3.2's closed form with M_p = 0.054.
    f.set_parameter("m_p", 0.054);
    const double Mp = 0.054, lp = 0.153, r = 0.0826, Jeq = 1.23e-4, Jp = 1.1e-4, g = 9.81;
    const double denom = Jp * Jeq + Mp * lp * lp * Jeq + Jp * Mp * r * r;
    CHECK(f.linearize(Eigen::VectorXd::Zero(4), u1(0.0)).A(3, 1) ==
          Approx(Mp * lp * g * (Jeq + Mp * r * r) / denom).epsilon(1e-13));
    try {
        f.set_parameter("Mp", 0.03);
        FAIL("no throw");
    } catch (const ValueError& e) {
        CHECK(e.field() == "params.Mp");
        CHECK_THAT(e.what(), Contains("m_p, l_p, r, J_eq"));
    }
    CHECK_THROWS_AS(f.set_parameter("r", -0.1), ValueError);
    CHECK_THROWS_AS(f.set_parameter("K_t", 0.0), ValueError);
}
