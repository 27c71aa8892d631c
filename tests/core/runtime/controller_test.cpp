// core/runtime/controller.hpp: the state feedback's input delay term, u -= K_u (u_held - u_op),
// against sums done by hand.
#include "core/runtime/controller.hpp"

#include <catch2/catch.hpp>

#include "core/control/errors.hpp"

using namespace fulcrum::core;

namespace {
// Two states, both measured exactly (no velocity differentiated): x_hat = y.
std::unique_ptr<Controller> feedback(StateFeedbackConfig c) {
    return make_state_feedback(std::move(c), make_finite_difference(2, {0, 1}, {-1, -1}, 0.01), 0.01);
}
StateFeedbackConfig config() {
    StateFeedbackConfig c;
    c.K = Eigen::RowVector2d(10, 0);
    c.K_u = Eigen::MatrixXd::Constant(1, 1, 0.5);
    c.x_op = Eigen::Vector2d::Zero();
    c.u_op = Eigen::VectorXd::Zero(1);
    c.balanced_state = 0;
    return c;
}
}  // namespace

TEST_CASE("the input delay term acts on the command sent a sample before, clamped to the actuator's limit", "[controller]") {
    const Eigen::Vector2d y(1, 0);
    const Eigen::VectorXd none = Eigen::VectorXd::Zero(1);
    SECTION("no limit") {
        auto ctl = feedback(config());
        ctl->reset(y);
        CHECK(ctl->update(0.00, y, none)(0) == Approx(-10.0));       // nothing held yet
        CHECK(ctl->update(0.01, y, none)(0) == Approx(-10.0 + 5.0));  // -10 x - 0.5 (-10)
        CHECK(ctl->update(0.02, y, none)(0) == Approx(-10.0 + 2.5));  // -10 x - 0.5 (-5)
    }
    SECTION("held at the 1 V limit: what the rig really applies") {
        StateFeedbackConfig c = config();
        c.u_limit = 1.0;
        auto ctl = feedback(c);
        ctl->reset(y);
        CHECK(ctl->update(0.00, y, none)(0) == Approx(-10.0));
        CHECK(ctl->update(0.01, y, none)(0) == Approx(-10.0 + 0.5));  // -10 x - 0.5 (-1)
        ctl->reset(y);                                                // a new run: the rig at 0
        CHECK(ctl->update(0.00, y, none)(0) == Approx(-10.0));
    }
    SECTION("outside the catch range the output and what is held are 0") {
        StateFeedbackConfig c = config();
        c.catch_rad = 0.5;
        auto ctl = feedback(c);
        ctl->reset(y);
        CHECK(ctl->update(0.00, Eigen::Vector2d(0.4, 0), none)(0) == Approx(-4.0));
        CHECK(ctl->update(0.01, Eigen::Vector2d(2.0, 0), none)(0) == 0.0);
        CHECK(ctl->update(0.02, Eigen::Vector2d(0.4, 0), none)(0) == Approx(-4.0));  // nothing held
    }
}

TEST_CASE("a K_u of the wrong shape is refused, naming controller.K_u", "[controller]") {
    StateFeedbackConfig c = config();
    c.K_u = Eigen::MatrixXd::Zero(2, 1);
    try {
        feedback(c);
        FAIL("accepted");
    } catch (const DimensionError& e) {
        CHECK(e.field() == "controller.K_u");
    }
}
