#include <catch2/catch.hpp>

#include <cmath>

#include "support/plant_steps.hpp"
#include "core/control/analysis.hpp"
#include "core/control/errors.hpp"
#include "core/plants/seesaw.hpp"
#include "support/seed_values.hpp"

using namespace fulcrum::core;
using fulcrum::test::rel_error;
using fulcrum::test::seed_values;
using fulcrum::test::to_matrix;
using Catch::Matchers::Contains;

using fulcrum::test::u1;
using fulcrum::test::rk4_step;

namespace {

Eigen::VectorXd vec(std::initializer_list<double> v) {
    Eigen::VectorXd x(v.size());
    Eigen::Index i = 0;
    for (double e : v) x(i++) = e;
    return x;
}

// Seed 000's a1..a8, b1, b2 (models.md 1.2), written out independently of the plant's code.
void analytic_ab(const SeesawParams& p, Eigen::MatrixXd& A, Eigen::MatrixXd& B) {
    const double g = p.g, mc = p.m_c, Dt = p.D_t, J = p.J_sw, H = p.m_sw * p.D_c;
    const double alpha = p.eta_m * p.eta_g * p.K_t * p.K_g / (p.R_m * p.r_mp);
    const double bb = p.B_c + p.eta_m * p.eta_g * p.K_t * p.K_m * p.K_g * p.K_g / (p.R_m * p.r_mp * p.r_mp);
    A = Eigen::MatrixXd::Zero(4, 4);
    A(0, 2) = A(1, 3) = 1.0;
    A(2, 0) = -mc * Dt * g / J;
    A(2, 1) = -g + Dt * g * H / J;
    A(2, 2) = -(J + mc * Dt * Dt) * bb / (mc * J);
    A(2, 3) = -Dt * p.B_sw / J;
    A(3, 0) = -g * mc / J;
    A(3, 1) = g * H / J;
    A(3, 2) = -Dt * bb / J;
    A(3, 3) = -p.B_sw / J;
    B = Eigen::MatrixXd::Zero(4, 1);
    B(2, 0) = (J + mc * Dt * Dt) * alpha / (mc * J);
    B(3, 0) = Dt * alpha / J;
}

}  // namespace

TEST_CASE("seesaw: upright linearization reproduces seed 000 eq. (35)", "[seesaw]") {
    const Seesaw s;
    const auto& ref = seed_values()["seesaw"];
    const StateSpace lin = s.linearize(s.operating_point("upright"), u1(0.0));
    CHECK(rel_error(lin.A, to_matrix(ref["A"])) < 1e-9);
    CHECK(rel_error(lin.B, to_matrix(ref["B"])) < 1e-9);
    // Entry by entry too: the small entries are not hidden by the large ones.
    const Eigen::MatrixXd Aref = to_matrix(ref["A"]);
    for (Eigen::Index i = 0; i < 4; ++i)
        for (Eigen::Index j = 0; j < 4; ++j) {
            INFO("A(" << i << ", " << j << ")");
            if (Aref(i, j) == 0.0) CHECK(lin.A(i, j) == 0.0);
            else CHECK(std::abs(lin.A(i, j) / Aref(i, j) - 1.0) < 1e-9);
        }
    CHECK(lin.C == (Eigen::MatrixXd(2, 4) << 1, 0, 0, 0, 0, 1, 0, 0).finished());
    CHECK(lin.D == Eigen::MatrixXd::Zero(2, 1));
    CHECK(lin.Ts == 0.0);
}

TEST_CASE("seesaw: open-loop poles give -13.7529, not the printed -13.5729", "[seesaw]") {
    const Seesaw s;
    const Eigen::VectorXcd p = poles(s.linearize(s.operating_point("upright"), u1(0.0)).A);
    double fast = 0.0, unstable = 0.0;
    for (Eigen::Index i = 0; i < p.size(); ++i) {
        fast = std::min(fast, p(i).real());
        unstable = std::max(unstable, p(i).real());
    }
    CHECK(fast == Approx(-13.7528852).epsilon(1e-8));
    CHECK(unstable == Approx(3.14222133).epsilon(1e-8));
}

TEST_CASE("seesaw: exact Jacobians agree with central differences of derivatives()", "[seesaw]") {
    const Seesaw s;
    const Eigen::MatrixXd r = fulcrum::test::random_matrix(5, 1, 17);
    const Eigen::VectorXd x = vec({0.2 * r(0), 0.1 * r(1), 0.5 * r(2), 0.8 * r(3)});  // inside the limits
    const double u = 2.0 * r(4);
    REQUIRE(std::abs(x(1)) < s.params().theta_lim);
    const StateSpace lin = s.linearize(x, u1(u));
    Eigen::MatrixXd A(4, 4), B(4, 1);
    for (int j = 0; j < 4; ++j) {
        const double h = 1e-6 * std::max(1.0, std::abs(x(j)));
        Eigen::VectorXd xp = x, xm = x;
        xp(j) += h;
        xm(j) -= h;
        A.col(j) = (s.derivatives(xp, u1(u)) - s.derivatives(xm, u1(u))) / (2.0 * h);
    }
    B = (s.derivatives(x, u1(u + 1e-6)) - s.derivatives(x, u1(u - 1e-6))) / 2e-6;
    CHECK(rel_error(lin.A, A) < 1e-7);
    CHECK(rel_error(lin.B, B) < 1e-7);
    CHECK(lin.A(2, 0) != Approx(-2.32832278481));  // away from the equilibrium it differs
}

TEST_CASE("seesaw: resting on the ground with the cart at the low end stays there", "[seesaw]") {
    for (double side : {+1.0, -1.0}) {
        // Seed 000's start (side +1): theta = +12.16 deg, cart at the low left end.
        const Seesaw s;
        const double lim = s.params().theta_lim;
        Eigen::VectorXd x = vec({-side * 0.374, side * lim, 0.0, 0.0});
        const Eigen::VectorXd d0 = s.derivatives(x, u1(0.0));
        CHECK(d0(1) == 0.0);
        CHECK(d0(3) == 0.0);
        CHECK(side * d0(2) < 0.0);  // the cart rolls down the fixed incline
        for (int k = 0; k < 3000; ++k) {
            x = rk4_step(s, x, 0.0, 1e-3);
            s.enforce_limits(x);
            REQUIRE(x(1) == side * lim);
            REQUIRE(x(3) == 0.0);
        }
        // ... into its end stop, where it stays.
        CHECK(x(0) == -side * s.params().x_lim);
        CHECK(x(2) == 0.0);
        CHECK(s.derivatives(x, u1(0.0)).isZero(0.0));
    }
}

TEST_CASE("seesaw: a large enough push lifts the arm off the ground", "[seesaw]") {
    const Seesaw s;
    const double lim = s.params().theta_lim;
    const Eigen::VectorXd x0 = vec({-0.374, lim, 0.0, 0.0});
    // Accelerating the cart hard to the left turns the track up by reaction (the free
    // theta_ddot then points away from the ground, so the contact releases).
    CHECK(s.derivatives(x0, u1(-40.0))(3) < 0.0);
    CHECK(s.derivatives(x0, u1(-10.0))(3) == 0.0);
    // Driving the cart up the incline at +6 V moves its weight past the pivot: lift-off.
    Eigen::VectorXd x = x0;
    double t_lift = -1.0;
    for (int k = 1; k <= 3000 && t_lift < 0.0; ++k) {
        x = rk4_step(s, x, 6.0, 1e-3);
        s.enforce_limits(x);
        if (x(1) < lim - 1e-3) t_lift = k * 1e-3;
    }
    INFO("lift-off at " << t_lift << " s, x_c = " << x(0));
    CHECK(t_lift > 0.1);
    CHECK(t_lift < 1.5);
    CHECK(x(3) < 0.0);
    CHECK(x(0) > 0.0);
}

TEST_CASE("seesaw: enforce_limits clamps the cart into its stops and the arm onto the ground", "[seesaw]") {
    const Seesaw s;
    const auto& p = s.params();
    // Cart past the right stop, moving into it: clamped, stopped; its impulse turns the arm.
    Eigen::VectorXd x = vec({0.45, 0.05, 0.3, 0.1});
    s.enforce_limits(x);
    CHECK(x(0) == p.x_lim);
    CHECK(x(2) == 0.0);
    const double M22 = p.J_sw + p.m_c * p.D_t * p.D_t + p.m_c * p.x_lim * p.x_lim;
    CHECK(x(3) == Approx(0.1 - p.m_c * p.D_t * 0.3 / M22).epsilon(1e-12));
    Eigen::VectorXd again = x;
    s.enforce_limits(again);
    CHECK(again == x);  // idempotent
    // Moving away from the stop keeps its velocity.
    x = vec({-0.5, 0.0, 0.2, 0.0});
    s.enforce_limits(x);
    CHECK(x(0) == -p.x_lim);
    CHECK(x(2) == 0.2);
    // Arm into the ground: theta clamped, theta_dot zeroed, along-track momentum kept.
    x = vec({0.0, p.theta_lim + 0.01, 0.1, 0.5});
    s.enforce_limits(x);
    CHECK(x(1) == p.theta_lim);
    CHECK(x(3) == 0.0);
    CHECK(x(2) == Approx(0.1 - p.D_t * 0.5).epsilon(1e-12));
    again = x;
    s.enforce_limits(again);
    CHECK(again == x);
}

TEST_CASE("seesaw: parameter overrides change the linearization as the formulas say", "[seesaw]") {
    Seesaw s;
    s.set_parameter("m_c", 1.5);  // doubled
    s.set_parameter("B_sw", 0.02);
    const StateSpace lin = s.linearize(s.operating_point("upright"), u1(0.0));
    Eigen::MatrixXd A, B;
    analytic_ab(s.params(), A, B);
    CHECK(rel_error(lin.A, A) < 1e-12);
    CHECK(rel_error(lin.B, B) < 1e-12);
    const StateSpace base = Seesaw().linearize(Eigen::VectorXd::Zero(4), u1(0.0));
    CHECK(lin.A(3, 0) == Approx(2.0 * base.A(3, 0)).epsilon(1e-12));  // A41 = -g m_c / J_sw
}

TEST_CASE("seesaw: a disturbance mass moves the balance point", "[seesaw]") {
    Seesaw s;
    s.set_parameter("m_d", 0.005);
    CHECK(s.params().x_d == 0.495);
    const Eigen::VectorXd x0 = s.operating_point("upright");
    CHECK(x0(0) == Approx(-0.005 * 0.495 / 0.75).epsilon(1e-12));
    CHECK(s.derivatives(x0, u1(0.0)).norm() < 1e-12);
    CHECK(s.derivatives(Eigen::VectorXd::Zero(4), u1(0.0))(3) < 0.0);  // the mass tips the right end down
}

TEST_CASE("seesaw: parameters, sensors and errors", "[seesaw]") {
    Seesaw s;
    const auto params = s.parameters();
    REQUIRE(params.size() == 19);
    CHECK(params[0].name == "m_c");
    CHECK(params[0].value == 0.75);
    CHECK(params[0].unit == "kg");
    CHECK(s.quantization_steps() == vec({2.275e-5, 0.0015, 0.0, 0.0}));
    CHECK(s.measured_states() == std::vector<Eigen::Index>{0, 1});
    CHECK(s.default_saturation_v() == 6.0);
    CHECK(s.balanced_signal() == "theta");
    CHECK(s.params().theta_lim == Approx(12.16 * M_PI / 180.0).epsilon(1e-15));
    CHECK(s.actuate(u1(3.3)) == u1(3.3));
    try {
        s.set_parameter("m_cart", 1.0);
        FAIL("no throw");
    } catch (const ValueError& e) {
        CHECK(e.field() == "params.m_cart");
        CHECK_THAT(e.what(), Contains("m_c, m_sw, J_sw"));
    }
    for (const auto& [name, bad] : std::vector<std::pair<std::string, double>>{
             {"m_c", 0.0}, {"J_sw", -1.0}, {"D_t", NAN}, {"eta_m", 1.5}, {"m_d", -0.1},
             {"theta_lim", 2.0}, {"x_d", INFINITY}}) {
        INFO(name);
        try {
            s.set_parameter(name, bad);
            FAIL("no throw");
        } catch (const ValueError& e) {
            CHECK(e.field() == "params." + name);
        }
    }
    CHECK(s.params().m_c == 0.75);  // a rejected value changes nothing
    CHECK_THROWS_AS(s.operating_point("downright"), ValueError);
    CHECK_THROWS_AS(s.derivatives(Eigen::VectorXd::Zero(3), u1(0.0)), DimensionError);
}
