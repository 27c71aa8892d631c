#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <string>

#include "requests/design.hpp"
#include "requests/run_request.hpp"

using fulcrum::requests::simulate;
using nlohmann::json;
using Catch::Matchers::Contains;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

// From hanging at rest, 20 s, the QUBE's default +-10 V, 2048-count encoders and the 50 rad/s
// high-pass velocity estimate; the balance gain is Fulcrum's own pole placement at 003 5.3.1's
// poles (K = [-3.384, 41.918, -1.974, 2.931]).
json qube_swing_up(const json& swing_up) {
    return {{"plant", "qube"},
            {"duration_s", 20},
            {"x0", {0, kPi, 0, 0}},
            {"controller",
             {{"method", "place"},
              {"poles", {{-2.8, 2.856}, {-2.8, -2.856}, -30, -40}},
              {"catch_deg", 5},
              {"swing_up", swing_up}}},
            {"metrics", {{"limits_deg", {{"pendulum", 5}}}}}};
}

struct Outcome {
    bool caught = false;
    double t_catch = 0, max_pend_after_deg = 0, max_arm = 0, max_u = 0;
};

// The acceptance: balance engaged (and kept to the end) within 15 s, then
// |pendulum| <= 5 deg from 1 s after the catch to the end.
Outcome run(const json& spec) {
    const auto sim = simulate(spec);
    const auto& r = *sim.recording;
    Outcome o;
    const json& engaged = sim.result["balance_engaged_s"];
    o.caught = engaged.is_number();
    o.max_arm = r.state(0).cwiseAbs().maxCoeff();
    o.max_u = r.input(0).cwiseAbs().maxCoeff();
    if (!o.caught) return o;
    o.t_catch = engaged.get<double>();
    const auto t = r.time();
    const auto pendulum = r.state(1);
    for (Eigen::Index k = 0; k < t.size(); ++k)
        if (t(k) >= o.t_catch + 1.0) o.max_pend_after_deg = std::max(o.max_pend_after_deg, std::abs(pendulum(k)) / kDeg);
    return o;
}

void require_accepted(const Outcome& o) {
    REQUIRE(o.caught);
    CHECK(o.t_catch <= 15.0);
    CHECK(o.max_pend_after_deg <= 5.0);
    CHECK(o.max_arm <= 3.0);  // no windup (003 eq. 47 alone: ~21 rad)
    CHECK(o.max_u <= 10.0 + 1e-12);
}

}  // namespace

TEST_CASE("QUBE: the default swing-up catches and balances within 15 s under +-10 V", "[swing_up]") {
    const Outcome o = run(qube_swing_up(json::object()));
    require_accepted(o);
    WARN("catch at " << o.t_catch << " s, max |pendulum| after catch + 1 s " << o.max_pend_after_deg
                     << " deg, max |arm| " << o.max_arm << " rad, max |u| " << o.max_u << " V");
    CHECK(o.t_catch <= 3.0);  // measured 1.46 s: first pass over the top
}

TEST_CASE("QUBE: the default swing-up is not tuned to one start or one parameter set", "[swing_up]") {
    struct Case {
        const char* name;
        json extra;
    };
    const Case cases[] = {
        {"pendulum 0.05 rad off hanging", {{"x0", {0, kPi - 0.05, 0, 0}}}},
        {"pendulum just past -pi", {{"x0", {0, -kPi + 0.01, 0, 0}}}},
        {"arm at 0.5 rad", {{"x0", {0.5, kPi, 0, 0}}}},
        {"motor dead zone +0.10/-0.12 V", {{"params", {{"dead_zone_pos_v", 0.10}, {"dead_zone_neg_v", -0.12}}}}},
        {"arm damping +30 %", {{"params", {{"b_r", 0.0027 * 1.3}}}}},
        {"arm damping -30 %", {{"params", {{"b_r", 0.0027 * 0.7}}}}},
        {"pendulum mass +10 %", {{"params", {{"m_p", 0.0264}}}}},
        {"encoder noise 2 mrad", {{"sensors", {{"noise_std", {0.002, 0.002}}}}}},
        {"+-9 V", {{"actuator", {{"saturation_v", 9}}}}},
    };
    for (const auto& c : cases) {
        INFO(c.name);
        json spec = qube_swing_up(json::object());
        spec.update(c.extra);
        require_accepted(run(spec));
    }
}

TEST_CASE("QUBE: the pieces the default needs", "[swing_up]") {
    SECTION("without the arm terms the arm winds up and the catch is lost") {
        const Outcome o = run(qube_swing_up({{"k_arm", 0}, {"k_arm_dot", 0}}));
        CHECK_FALSE((o.caught && o.max_pend_after_deg <= 5.0 && o.max_arm <= 3.0));
    }
    SECTION("with E_r = 2 mgl exactly the pendulum turns short of the catch range") {
        CHECK_FALSE(run(qube_swing_up({{"energy_ratio", 1.0}})).caught);
    }
    SECTION("003 eq. (47)'s linear voltage map (no friction or coupling compensation) stalls") {
        CHECK_FALSE(run(qube_swing_up({{"voltage", "linear"}})).caught);
    }
}

TEST_CASE("controller.swing_up: fields are checked", "[swing_up]") {
    auto expect = [](const json& su, const std::string& field) {
        try {
            simulate(qube_swing_up(su));
            FAIL("no error for " << su.dump());
        } catch (const fulcrum::core::Error& e) {
            CHECK(e.field() == field);
        }
    };
    expect({{"k_e", -1}}, "controller.swing_up.k_e");
    expect({{"a_max", 0}}, "controller.swing_up.a_max");
    expect({{"energy_ratio", 0}}, "controller.swing_up.energy_ratio");
    expect({{"release_deg", -1}}, "controller.swing_up.release_deg");
    expect({{"max_catch_speed", -1}}, "controller.swing_up.max_catch_speed");
    expect({{"voltage", "pwm"}}, "controller.swing_up.voltage");
    expect({{"voltage", 3}}, "controller.swing_up.voltage");
    expect({{"kE", 1}}, "controller.swing_up.kE");
}
