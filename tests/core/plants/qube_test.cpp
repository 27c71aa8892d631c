#include <catch2/catch.hpp>

#include <cmath>

#include "support/plant_steps.hpp"
#include "core/control/analysis.hpp"
#include "core/control/errors.hpp"
#include "core/plants/qube.hpp"
#include "support/seed_values.hpp"

using namespace fulcrum::core;
using fulcrum::test::rel_error;
using Catch::Matchers::Contains;

using fulcrum::test::u1;

namespace {

// The generic rotary-pendulum upright linearization (docs/models.md, "Rotary pendulum"),
// written out from Quanser's published values independently of the plant's code.
void analytic_upright(double b_r, double b_p, Eigen::MatrixXd& A, Eigen::MatrixXd& B) {
    const double mr = 0.095, Lr = 0.085, mp = 0.024, Lp = 0.129, l = Lp / 2, g = 9.81;
    const double kt = 0.042, km = 0.042, Rm = 8.4;
    const double a0 = mr * Lr * Lr / 12 + mp * Lr * Lr, b0 = mp * Lp * Lp / 12 + mp * l * l, c = mp * Lr * l;
    const double D = a0 * b0 - c * c, beta_r = b_r + kt * km / Rm;
    A = Eigen::MatrixXd::Zero(4, 4);
    A(0, 2) = A(1, 3) = 1.0;
    A(2, 1) = c * mp * g * l / D;
    A(2, 2) = -b0 * beta_r / D;
    A(2, 3) = -c * b_p / D;
    A(3, 1) = a0 * mp * g * l / D;
    A(3, 2) = -c * beta_r / D;
    A(3, 3) = -a0 * b_p / D;
    B = Eigen::MatrixXd::Zero(4, 1);
    B(2, 0) = b0 * kt / (Rm * D);
    B(3, 0) = c * kt / (Rm * D);
}

}  // namespace

TEST_CASE("qube: upright linearization gives REFERENCE.md's A and B", "[qube]") {
    const Qube q;
    const StateSpace lin = q.linearize(q.operating_point("upright"), u1(0.0));
    // REFERENCE.md, to the digits it prints.
    CHECK(lin.A(2, 1) == Approx(149.3).margin(0.05));
    CHECK(lin.A(3, 1) == Approx(261.6).margin(0.05));
    CHECK(lin.B(2, 0) == Approx(49.7).margin(0.05));
    CHECK(lin.B(3, 0) == Approx(49.1).margin(0.05));
    // And the closed forms with the identified dampings, to rounding.
    Eigen::MatrixXd A, B;
    analytic_upright(0.0027, 0.000043, A, B);
    CHECK(rel_error(lin.A, A) < 1e-12);
    CHECK(rel_error(lin.B, B) < 1e-12);
    CHECK(lin.C == (Eigen::MatrixXd(2, 4) << 1, 0, 0, 0, 0, 1, 0, 0).finished());
    CHECK(lin.D == Eigen::MatrixXd::Zero(2, 1));
    // One unstable pole at +12.356 (models.md 4.3).
    const Eigen::VectorXcd p = poles(lin.A);
    double worst = -1e9;
    for (Eigen::Index i = 0; i < p.size(); ++i) worst = std::max(worst, p(i).real());
    CHECK(worst == Approx(12.3562961).epsilon(1e-7));
}

TEST_CASE("qube: the 'quanser' parameter set changes only the dampings", "[qube]") {
    const Qube def = Qube::with_parameter_set("default");
    const Qube qs = Qube::with_parameter_set("quanser");
    CHECK(def.params().b_r == 0.0027);
    CHECK(def.params().b_p == 0.000043);
    CHECK(qs.params().b_r == 0.0015);
    CHECK(qs.params().b_p == 0.0005);
    const StateSpace lin = qs.linearize(Eigen::VectorXd::Zero(4), u1(0.0));
    Eigen::MatrixXd A, B;
    analytic_upright(0.0015, 0.0005, A, B);
    CHECK(rel_error(lin.A, A) < 1e-12);
    CHECK(lin.A(2, 2) == Approx(-17.0068).epsilon(1e-5));
    CHECK(lin.A(3, 3) == Approx(-8.61356).epsilon(1e-5));
    CHECK(rel_error(lin.B, def.linearize(Eigen::VectorXd::Zero(4), u1(0.0)).B) < 1e-15);
    try {
        Qube::with_parameter_set("identified-2019");
        FAIL("no throw");
    } catch (const ValueError& e) {
        CHECK(e.field() == "parameter_set");
        CHECK_THAT(e.what(), Contains("default, quanser"));
    }
}

TEST_CASE("qube: the hanging linearization is stable with the mirrored sign structure", "[qube]") {
    const Qube q;
    const Eigen::VectorXd x0 = q.operating_point("downright");
    CHECK(x0(1) == Approx(M_PI));
    CHECK(q.derivatives(x0, u1(0.0)).norm() < 1e-12);
    const StateSpace lin = q.linearize(x0, u1(0.0));
    CHECK(lin.A(3, 1) == Approx(-261.609).epsilon(1e-5));  // restoring gravity
    CHECK(lin.A(2, 1) == Approx(149.275).epsilon(1e-5));
    CHECK(lin.B(2, 0) == Approx(49.7275).epsilon(1e-5));
    CHECK(lin.B(3, 0) == Approx(-49.1493).epsilon(1e-5));  // the arm's push swings it back
    const Eigen::VectorXcd p = poles(lin.A);
    for (Eigen::Index i = 0; i < p.size(); ++i) CHECK(p(i).real() < 1e-9);
    // Without any damping it is marginal: the pendulum mode is a pure oscillation.
    Qube undamped;
    undamped.set_parameter("b_r", 0.0);
    undamped.set_parameter("b_p", 0.0);
    undamped.set_parameter("k_m", 0.0);
    const Eigen::VectorXcd p0 = poles(undamped.linearize(x0, u1(0.0)).A);
    for (Eigen::Index i = 0; i < p0.size(); ++i) CHECK(std::abs(p0(i).real()) < 1e-9);
}

TEST_CASE("qube: exact Jacobians agree with central differences of derivatives()", "[qube]") {
    const Qube q;
    const Eigen::MatrixXd r = fulcrum::test::random_matrix(5, 1, 23);
    Eigen::VectorXd x(4);
    x << 1.3 * r(0), 2.0 * r(1), 4.0 * r(2), 6.0 * r(3);
    const double u = 3.0 * r(4);
    const StateSpace lin = q.linearize(x, u1(u));
    Eigen::MatrixXd A(4, 4);
    for (int j = 0; j < 4; ++j) {
        const double h = 1e-6 * std::max(1.0, std::abs(x(j)));
        Eigen::VectorXd xp = x, xm = x;
        xp(j) += h;
        xm(j) -= h;
        A.col(j) = (q.derivatives(xp, u1(u)) - q.derivatives(xm, u1(u))) / (2.0 * h);
    }
    const Eigen::MatrixXd B = (q.derivatives(x, u1(u + 1e-6)) - q.derivatives(x, u1(u - 1e-6))) / 2e-6;
    CHECK(rel_error(lin.A, A) < 1e-7);
    CHECK(rel_error(lin.B, B) < 1e-7);
}

TEST_CASE("qube: pendulum wrapping, dead zone, sensors", "[qube]") {
    Qube q;
    Eigen::VectorXd x(4);
    x << 7.0, 3.0 * M_PI, 1.0, 2.0;
    q.enforce_limits(x);
    CHECK(x(0) == 7.0);  // the arm is not wrapped
    CHECK(x(1) == Approx(M_PI));
    CHECK(x(1) > 0.0);
    x(1) = -M_PI;
    q.enforce_limits(x);
    CHECK(x(1) == M_PI);  // (-pi, pi]
    x(1) = -0.5 - 4.0 * M_PI;
    q.enforce_limits(x);
    CHECK(x(1) == Approx(-0.5).epsilon(1e-12));
    Eigen::VectorXd again = x;
    q.enforce_limits(again);
    CHECK(again == x);

    CHECK(q.actuate(u1(0.05)) == u1(0.05));  // off by default
    q.set_parameter("dead_zone_pos_v", 0.10);
    q.set_parameter("dead_zone_neg_v", -0.12);
    CHECK(q.actuate(u1(0.05))(0) == 0.0);
    CHECK(q.actuate(u1(-0.11))(0) == 0.0);
    CHECK(q.actuate(u1(0.2))(0) == 0.2);
    CHECK(q.actuate(u1(-0.5))(0) == -0.5);
    CHECK_THROWS_AS(q.set_parameter("dead_zone_neg_v", 0.1), ValueError);

    const double step = 2.0 * M_PI / 2048.0;
    CHECK(q.quantization_steps()(0) == step);
    CHECK(q.quantization_steps()(1) == step);
    CHECK(q.quantization_steps().tail(2).isZero(0.0));
    CHECK(q.default_saturation_v() == 10.0);
    CHECK(q.balanced_signal() == "pendulum");
    CHECK(q.state_names() == std::vector<std::string>{"arm", "pendulum", "arm_dot", "pendulum_dot"});
}

TEST_CASE("qube: parameter overrides and errors", "[qube]") {
    Qube q;
    q.set_parameter("b_p", 0.001);
    Eigen::MatrixXd A, B;
    analytic_upright(0.0027, 0.001, A, B);
    CHECK(rel_error(q.linearize(Eigen::VectorXd::Zero(4), u1(0.0)).A, A) < 1e-12);
    // Doubling the pendulum mass (inertias kept, as documented) changes the gravity entry.
    Qube heavy;
    heavy.set_parameter("m_p", 0.048);
    CHECK(heavy.linearize(Eigen::VectorXd::Zero(4), u1(0.0)).A(3, 1) != Approx(261.609).epsilon(1e-3));
    try {
        q.set_parameter("Jr", 1.0);
        FAIL("no throw");
    } catch (const ValueError& e) {
        CHECK(e.field() == "params.Jr");
        CHECK_THAT(e.what(), Contains("J_r"));
    }
    CHECK_THROWS_AS(q.set_parameter("L_p", 0.0), ValueError);
    CHECK_THROWS_AS(q.set_parameter("b_r", -1e-3), ValueError);
    CHECK_THROWS_AS(q.set_parameter("R_m", NAN), ValueError);
    CHECK_THROWS_AS(q.operating_point("sideways"), ValueError);
}
