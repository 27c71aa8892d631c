#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>

#include "core/constants.hpp"
#include "core/runtime/controller.hpp"
#include "core/control/errors.hpp"
#include "core/runtime/estimator.hpp"
#include "core/plants/qube.hpp"
#include "core/runtime/swing_up.hpp"

using namespace fulcrum::core;

namespace {


SwingUpConfig qube_config(const Qube& q) {
    const QubeParams& p = q.params();
    SwingUpConfig s;
    const double l = p.L_p / 2;
    s.J_pivot = p.J_p + p.m_p * l * l;
    s.mgl = p.m_p * p.g * l;
    s.arm_radius = p.L_r;
    return s;
}

StateFeedbackConfig balance_config(double catch_deg) {
    StateFeedbackConfig b;
    b.K = Eigen::RowVector4d(-3.384, 41.918, -1.974, 2.931);  // 003 5.3.1 pole placement
    b.x_op = Eigen::VectorXd::Zero(4);
    b.u_op = Eigen::VectorXd::Zero(1);
    b.wrapped_states = {1};
    b.catch_rad = catch_deg * fulcrum::kDegree;
    return b;
}

// The full state as the measurement, positions only (velocities passed through unchanged):
// the law sees the true state.
std::unique_ptr<Controller> exact_swing_up(const Qube& q, const SwingUpConfig& s, double catch_deg = 5) {
    auto est = make_finite_difference(4, {0, 1, 2, 3}, {-1, -1, -1, -1}, 0.001);
    return make_swing_up(balance_config(catch_deg), s, std::move(est), q, 0.001);
}

Eigen::VectorXd state(double arm, double pend, double arm_dot, double pend_dot) {
    Eigen::VectorXd x(4);
    x << arm, pend, arm_dot, pend_dot;
    return x;
}

// d/dt of the pendulum's own energy J_pivot pd^2 / 2 + mgl (1 + cos p) on the plant.
double pendulum_power(const Qube& q, const SwingUpConfig& s, const Eigen::VectorXd& x, double u) {
    const Eigen::VectorXd dx = q.derivatives(x, Eigen::VectorXd::Constant(1, u));
    return s.J_pivot * x(3) * dx(3) - s.mgl * std::sin(x(1)) * x(3);
}

}  // namespace

TEST_CASE("swing-up pump: sign, saturation and the start from rest", "[swing_up]") {
    SwingUpConfig s;
    s.k_e = 1000;
    s.a_max = 5;
    CHECK(swing_up_pump(s, 0.0, 0.03, +1.0) == Approx(5.0));    // far below E_r: saturated
    CHECK(swing_up_pump(s, 0.0, 0.03, -1.0) == Approx(-5.0));
    CHECK(swing_up_pump(s, 0.029, 0.03, +2.0) == Approx(1.0));  // proportional: k_e (E_r - E)
    CHECK(swing_up_pump(s, 0.031, 0.03, +2.0) == Approx(-1.0)); // above E_r: brakes
    CHECK(swing_up_pump(s, 0.0, 0.03, 0.0) == Approx(5.0));     // at rest: push anyway
}

TEST_CASE("swing-up: the voltage makes the arm accelerate as commanded and pumps energy the right way",
          "[swing_up]") {
    const Qube q;
    SwingUpConfig s = qube_config(q);
    s.k_e = 200;  // proportional over most of the range, so the check sees k_e (E_r - E)
    s.a_max = 100;
    s.k_arm = 3;
    s.k_arm_dot = 0.3;
    const double Er = 2 * s.mgl * s.energy_ratio;
    // Below and above E_r, both swing directions, both half planes, arm off centre and moving.
    for (const auto& x : {state(0.4, 2.5, 1.5, 6.0), state(-0.3, -2.0, -2.0, 8.0), state(1.0, 1.2, 0.5, -3.0),
                          state(0.0, -0.7, 3.0, -9.0), state(-0.8, 3.0, -1.0, 25.0), state(0.2, -2.9, 0.0, -24.0)}) {
        INFO("x = " << x.transpose());
        auto c = exact_swing_up(q, s);
        c->reset(x);
        const double u = c->update(0.0, x, Eigen::VectorXd::Zero(1))(0);
        REQUIRE(c->mode() == 2);
        const double E = 0.5 * s.J_pivot * x(3) * x(3) + s.mgl * (1 + std::cos(x(1)));
        const double h = std::cos(x(1));  // sign of d(pendulum_ddot)/d(arm_ddot) on the QUBE
        const double pump = std::clamp(s.k_e * (Er - E) * (x(3) * h > 0 ? 1.0 : -1.0), -s.a_max, s.a_max);
        const double a = pump - s.k_arm * x(0) - s.k_arm_dot * x(2);
        // Model inversion: the plant's arm acceleration at u is exactly a / L_r.
        const Eigen::VectorXd dx = q.derivatives(x, Eigen::VectorXd::Constant(1, u));
        CHECK(dx(2) == Approx(a / s.arm_radius).epsilon(1e-9).margin(1e-9));
        // The pump alone (arm terms off) moves E towards E_r (up to the small friction and
        // centrifugal terms, which are why the check is on pumps of 1 m/s^2 or more).
        SwingUpConfig s0 = s;
        s0.k_arm = s0.k_arm_dot = 0;
        auto c0 = exact_swing_up(q, s0);
        c0->reset(x);
        const double u0 = c0->update(0.0, x, Eigen::VectorXd::Zero(1))(0);
        const double P0 = pendulum_power(q, s0, x, u0);
        // Against the voltage that holds the arm's acceleration at 0 (no pumping).
        const double f0 = q.derivatives(x, Eigen::VectorXd::Zero(1))(2);
        const double g_arm = q.derivatives(x, Eigen::VectorXd::Ones(1))(2) - f0;
        const double P_free = pendulum_power(q, s0, x, -f0 / g_arm);
        if (std::abs(pump) >= 1.0) {
            if (E < Er) CHECK(P0 > P_free);
            else CHECK(P0 < P_free);
        }
    }
}

TEST_CASE("swing-up: 003 eq. (47)'s printed sign would drain the energy in Fulcrum's frame", "[swing_up]") {
    // Eq. (47) as printed, a = sat(k_e (E_r - E) sgn(thd cos th)) with th = pendulum + pi, is
    // -sgn(pendulum_dot cos pendulum): the opposite of the law above.
    const Qube q;
    SwingUpConfig s = qube_config(q);
    s.k_arm = s.k_arm_dot = 0;
    const Eigen::VectorXd x = state(0, 2.6, 0, 5.0);  // below the horizontal, swinging up
    auto c = exact_swing_up(q, s);
    c->reset(x);
    const double u = c->update(0.0, x, Eigen::VectorXd::Zero(1))(0);
    const Eigen::VectorXd d0 = q.derivatives(x, Eigen::VectorXd::Zero(1));
    const double g_arm = q.derivatives(x, Eigen::VectorXd::Ones(1))(2) - d0(2);
    // sgn(thd cos th) = sgn(5 cos(2.6 + pi)) = +1 and E < E_r: the printed law pushes +a_max.
    const double a_printed = +s.a_max;
    const double u_printed = (a_printed / s.arm_radius - d0(2)) / g_arm;
    CHECK(pendulum_power(q, s, x, u) > 0);
    CHECK(pendulum_power(q, s, x, u_printed) < 0);
}

TEST_CASE("swing-up: catch at catch_deg, hold to release_deg, then swing up again", "[swing_up]") {
    const Qube q;
    SwingUpConfig s = qube_config(q);
    s.release_rad = 30 * fulcrum::kDegree;
    auto c = exact_swing_up(q, s, 5);
    const Eigen::VectorXd u0 = Eigen::VectorXd::Zero(1);
    c->reset(state(0, 10 * fulcrum::kDegree, 0, 0));
    auto mode_at = [&](double deg, double pd = 0.0) {
        c->update(0.0, state(0, deg * fulcrum::kDegree, 0, pd), u0);
        return c->mode();
    };
    CHECK(mode_at(10) == 2);   // outside the catch range
    CHECK(mode_at(4) == 1);    // caught
    CHECK(mode_at(20) == 1);   // held: inside the release range
    CHECK(mode_at(-25) == 1);
    CHECK(mode_at(35) == 2);   // lost
    CHECK(mode_at(20) == 2);   // not caught again until within 5 deg
    CHECK(mode_at(-3) == 1);
    // Balance mode gives the state feedback's voltage.
    const Eigen::VectorXd x = state(0.1, 2 * fulcrum::kDegree, 0.3, -0.5);
    const double u = c->update(0.0, x, u0)(0);
    CHECK(u == Approx(-(balance_config(5).K * x)(0)));

    SECTION("max_catch_speed keeps a fast pass from being caught") {
        s.max_catch_speed = 5.0;
        auto c2 = exact_swing_up(q, s, 5);
        c2->reset(state(0, 10 * fulcrum::kDegree, 0, 0));
        c2->update(0.0, state(0, 2 * fulcrum::kDegree, 0, 8.0), u0);
        CHECK(c2->mode() == 2);
        c2->update(0.0, state(0, 2 * fulcrum::kDegree, 0, 3.0), u0);
        CHECK(c2->mode() == 1);
    }
    SECTION("release_deg below catch_deg acts as catch_deg") {
        s.release_rad = 1 * fulcrum::kDegree;
        auto c3 = exact_swing_up(q, s, 5);
        c3->reset(state(0, 3 * fulcrum::kDegree, 0, 0));
        c3->update(0.0, state(0, 3 * fulcrum::kDegree, 0, 0), u0);
        CHECK(c3->mode() == 1);
        c3->update(0.0, state(0, 4.5 * fulcrum::kDegree, 0, 0), u0);
        CHECK(c3->mode() == 1);
        c3->update(0.0, state(0, 6 * fulcrum::kDegree, 0, 0), u0);
        CHECK(c3->mode() == 2);
    }
}

TEST_CASE("swing-up: the velocity filter does not see the 2 pi jump at the hanging position", "[swing_up]") {
    // The rig reports the pendulum in (-pi, pi]; swinging through pi at 10 rad/s, the high-pass
    // velocity must stay near 10 rad/s (a filter on the wrapped angle reads about 300 rad/s).
    const Qube q;
    const SwingUpConfig s = qube_config(q);
    const double Ts = 0.001, w = 10.0;
    auto est = make_high_pass(4, {0, 1}, {2, 3}, Ts, 50.0);
    auto c = make_swing_up(balance_config(5), s, std::move(est), q, Ts);
    Eigen::VectorXd y(2);
    y << 0.0, wrap_pi(fulcrum::kPi - 0.5);
    c->reset(y);
    double worst = 0;
    for (int k = 1; k <= 1000; ++k) {
        const double p = fulcrum::kPi - 0.5 + w * k * Ts;  // crosses pi at k = 50
        y << 0.0, wrap_pi(p);
        c->update(k * Ts, y, Eigen::VectorXd::Zero(1));
        if (k > 200) worst = std::max(worst, std::abs(c->estimate()(3) - w));
        CHECK(std::abs(c->estimate()(1)) <= fulcrum::kPi + 1e-12);  // the estimate is wrapped again
    }
    CHECK(worst < 0.01);
}

TEST_CASE("swing-up: errors", "[swing_up]") {
    const Qube q;
    SwingUpConfig s = qube_config(q);
    auto est = [] { return make_finite_difference(4, {0, 1}, {2, 3}, 0.001); };
    CHECK_THROWS_AS(make_swing_up(balance_config(0), s, est(), q, 0.001), ValueError);
    s.arm_radius = 0;
    CHECK_THROWS_AS(make_swing_up(balance_config(5), s, est(), q, 0.001), ValueError);
}
