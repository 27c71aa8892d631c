#include "requests/plant_request.hpp"

#include <catch2/catch.hpp>
#include <cmath>

#include "core/constants.hpp"
#include "core/plants/plant_registry.hpp"
#include "core/plants/plant_support.hpp"
#include "requests/checks_json.hpp"
#include "requests/design.hpp"
#include "requests/run_request.hpp"
#include "support/test_plant.hpp"

using fulcrum::requests::RequestError;
using nlohmann::json;
using Catch::Matchers::Contains;
using Catch::Matchers::EndsWith;

TEST_CASE("GET /api/plants' facts: each rig declares its checks, presets and defaults", "[plants]") {
    const json seesaw = fulcrum::requests::plant_json(*fulcrum::core::make_plant("seesaw"));
    CHECK(seesaw["default"] == true);
    CHECK(seesaw["wrapped_states"].empty());
    CHECK(seesaw["catch"]["applies"] == false);
    CHECK(seesaw["swing_up"]["available"] == false);
    CHECK(seesaw["checks"][0]["metric"] == "balance_time_s");
    CHECK(seesaw["checks"][0]["threshold"] == 5.0);      // seed 000: t_b < 5 s
    CHECK(seesaw["checks"][1]["threshold"] == 0.02);     // seed 000: I_p < 0.02 rad
    CHECK(seesaw["presets"][0]["x0"][1] == 0.212232037043);  // on its stop at 12.16 deg
    CHECK(seesaw["default_design"]["Q_diag"] == json({2000, 6000, 0, 0}));  // LQR1, Table 4
    const json qube = fulcrum::requests::plant_json(*fulcrum::core::make_plant("qube"));
    CHECK(qube["default"] == false);
    CHECK(qube["wrapped_states"] == json({"pendulum"}));
    CHECK(qube["swing_up"]["available"] == true);
    CHECK(seesaw["checks"][2]["metric"] == "stays_balanced");
    // Seed 003 states no balance requirement: the QUBE is judged by staying balanced alone,
    // not by the Arduino rig's seed 001 bounds.
    REQUIRE(qube["checks"].size() == 1);
    CHECK(qube["checks"][0]["metric"] == "stays_balanced");
    const json furuta = fulcrum::requests::plant_json(*fulcrum::core::make_plant("furuta"));
    CHECK_THAT(furuta["swing_up"]["reason"].get<std::string>(), Contains("L_r"));
    // Seed 001, chapter 7: theta_spread < 60 deg, alpha_spread < 6 deg.
    REQUIRE(furuta["checks"].size() == 3);
    CHECK(furuta["checks"][1]["metric"] == "spread.arm.rms4");
    CHECK(furuta["checks"][1]["threshold"] == 60.0);
    CHECK(furuta["checks"][2]["metric"] == "spread.pendulum.rms4");
    CHECK(furuta["checks"][2]["threshold"] == 6.0);
    CHECK(fulcrum::requests::check_limits_deg(*fulcrum::core::make_plant("furuta")).empty());
}

TEST_CASE("swing-up is refused by what the plant declares, with its reason", "[plants]") {
    for (const char* id : {"seesaw", "furuta"}) {
        json spec = {{"plant", id}, {"duration_s", 1}, {"controller", {{"method", "place"}}}};
        spec["controller"]["poles"] = fulcrum::requests::plant_json(*fulcrum::core::make_plant(id))["default_design"]["poles"];
        spec["controller"]["swing_up"] = json::object();
        try {
            fulcrum::requests::prepare_run(spec);
            FAIL("no error");
        } catch (const RequestError& e) {
            CHECK(e.field() == "controller.swing_up");
            CHECK_THAT(e.what(), Contains("has no swing-up"));
        }
    }
}

TEST_CASE("a plant registered by a test runs through the request layer with its own checks", "[plants][test_plant]") {
    fulcrum::test::register_test_plant();
    const auto ids = fulcrum::core::plant_ids();
    CHECK(std::find(ids.begin(), ids.end(), "test_cart") != ids.end());
    const json plant = fulcrum::requests::plant_json(*fulcrum::core::make_plant("test_cart"));
    CHECK(plant["default"] == false);
    CHECK(plant["states"] == json({"p", "v"}));
    CHECK_FALSE(plant.contains("schematic"));
    // Poles at -4 and -5 on the linear model with exact sensors: from p0 = 0.2 m at rest,
    // p(t) = p0 (5 e^{-4t} - 4 e^{-5t}), so |p| stays below the 0.05 band from the root of
    // 5 e^{-4t} - 4 e^{-5t} = 0.25, found here by bisection (an independent reference).
    json spec = {{"plant", "test_cart"},
                 {"model", "linear"},
                 {"duration_s", 4},
                 {"x0", {0.2, 0}},
                 {"sensors", {{"ideal", true}}},
                 {"actuator", {{"saturation_v", nullptr}}},
                 {"controller", {{"method", "place"}, {"poles", plant["default_design"]["poles"]}}}};
    const auto sim = fulcrum::requests::simulate(spec);
    double lo = 0, hi = 3;
    for (int i = 0; i < 60; ++i) {
        const double mid = 0.5 * (lo + hi);
        (5 * std::exp(-4 * mid) - 4 * std::exp(-5 * mid) > 0.25 ? lo : hi) = mid;
    }
    const json& m = sim.result["metrics"];
    INFO(m.dump());
    CHECK(m["balance_time_s"].get<double>() == Approx(lo).margin(2e-3));
    const json& checks = m["checks"];
    REQUIRE(checks.size() == 2);
    CHECK(checks[0]["id"] == "balance_time");
    CHECK(checks[0]["pass"] == true);  // t_b ~ 0.605 s < 3 s
    CHECK(checks[0]["value"] == m["balance_time_s"]);
    CHECK_THAT(checks[0]["detail"].get<std::string>(), Contains("t_b = 0.60"));
}

TEST_CASE("a check on an undefined metric fails with the metric's reason", "[plants]") {
    const std::vector<fulcrum::core::SuccessCheck> checks = {
        {"balance_time", "t_b < 5 s", "balance_time_s", 5.0, "s", "seed 000 specification"},
        {"limits.arm", "|arm| < 30 deg after t_b", "limits.arm", 30.0, "deg", "seed 001"}};
    const json metrics = {{"balance_time_s", nullptr},
                          {"limits", {{"arm", {{"max_abs_deg", nullptr}}}}},
                          {"reasons", {{"balance_time_s", "never within the band"}}}};
    const json v = fulcrum::requests::evaluate_checks(checks, metrics);
    CHECK(v[0]["pass"] == false);
    CHECK(v[0]["detail"] == "undefined: never within the band");
    CHECK(v[1]["pass"] == false);
    CHECK(v[1]["value"].is_null());
    const json ok = fulcrum::requests::evaluate_checks(checks, {{"balance_time_s", 1.8}, {"limits", {{"arm", {{"max_abs_deg", 12.5}}}}}});
    CHECK(ok[0]["pass"] == true);
    CHECK(ok[1]["pass"] == true);
    CHECK(ok[1]["detail"] == "max |arm| = 12.5 deg");
    // At the threshold is not below it.
    CHECK(fulcrum::requests::evaluate_checks(checks, {{"balance_time_s", 5.0}})[0]["pass"] == false);
}

TEST_CASE("seed 001's spread checks read the RMS-4 spreads in degrees: its run 1 passes, a spread over 6 deg fails", "[plants]") {
    const auto checks = fulcrum::core::make_plant("furuta")->facts().checks;
    const double deg = fulcrum::kDegree;
    // Seed 001, section 6.3, run 1: RMS-4 spreads theta (arm) 28.79 deg, alpha (pendulum) 5.52
    // deg, well within its bounds; its RMS-6 of alpha (6.09 deg) would not be.
    auto metrics = [&](double arm_deg, double pendulum_deg) {
        return json{{"band", 0.05}, {"signal_unit", "rad"},
                    {"after_balance", {{"time_out_of_band_s", 0.0}, {"exits", 0}, {"in_band_at_end", true}, {"duration_s", 10.0}}},
                    {"spread", {{"arm", {{"rms4", arm_deg * deg}}}, {"pendulum", {{"rms4", pendulum_deg * deg}}}}}};
    };
    const json run1 = fulcrum::requests::evaluate_checks(checks, metrics(28.79, 5.52));
    CHECK(run1[1]["pass"] == true);
    CHECK(run1[1]["value"].get<double>() == Approx(28.79));
    CHECK(run1[1]["detail"] == "RMS-4 spread of arm = 28.79 deg");
    CHECK(run1[2]["pass"] == true);
    CHECK(fulcrum::requests::verdict_json(run1)["result"] == "pass");
    const json wide = fulcrum::requests::evaluate_checks(checks, metrics(28.79, 6.09));
    CHECK(wide[2]["pass"] == false);
    const json v = fulcrum::requests::verdict_json(wide);
    CHECK(v["result"] == "fail");
    CHECK(v["failed"] == json({"spread.pendulum"}));
    CHECK_THAT(v["text"].get<std::string>(), Contains("1 of 3 checks fail") && Contains("6.09 deg"));
    CHECK(fulcrum::requests::verdict_json(json::array())["result"] == "none");
}

TEST_CASE("the stays-balanced check: within its allowance and in the band at the end, or it fails saying how long the rig was out", "[plants]") {
    const std::vector<fulcrum::core::SuccessCheck> checks = {fulcrum::core::plant_support::stays_balanced_check("theta")};
    auto metrics = [](double out_s, int exits, bool at_end) {
        return json{{"band", 0.05}, {"signal_unit", "rad"},
                    {"after_balance", {{"time_out_of_band_s", out_s}, {"exits", exits}, {"first_exit_s", exits ? json(0.32) : json()},
                                       {"in_band_at_end", at_end}, {"duration_s", 5.75}}}};
    };
    const json never = fulcrum::requests::evaluate_checks(checks, metrics(0.0, 0, true));
    CHECK(never[0]["pass"] == true);
    CHECK(never[0]["detail"] == "never left the +-0.05 rad band of the 5.75 s after t_b");
    CHECK(fulcrum::requests::evaluate_checks(checks, metrics(0.5, 1, true))[0]["pass"] == true);  // at the allowance
    const json out = fulcrum::requests::evaluate_checks(checks, metrics(1.45, 1, true));
    CHECK(out[0]["pass"] == false);
    CHECK(out[0]["detail"] == "out of the +-0.05 rad band for 1.45 s of the 5.75 s after t_b (first left at t = 0.32 s, 1 time)");
    const json falling = fulcrum::requests::evaluate_checks(checks, metrics(0.1, 1, false));
    CHECK(falling[0]["pass"] == false);
    CHECK_THAT(falling[0]["detail"].get<std::string>(), EndsWith("outside the band at the end of the run"));
    // No t_b: the check fails with t_b's reason.
    const json none = fulcrum::requests::evaluate_checks(
        checks, {{"after_balance", {{"time_out_of_band_s", nullptr}}},
                 {"reasons", {{"after_balance.time_out_of_band_s", "no balance time: never within +-0.05 of zero"}}}});
    CHECK(none[0]["pass"] == false);
    CHECK(none[0]["detail"] == "undefined: no balance time: never within +-0.05 of zero");
}

TEST_CASE("every rig's own default design (the editors' start) is accepted and designs: the QUBE's seed 003 R = 5e12 too", "[plants][design]") {
    // The entry-magnitude cap once refused the QUBE's default R, so its page opened on a
    // design that failed ("R must be at most 1e12 in magnitude").
    for (const std::string& id : fulcrum::core::plant_ids()) {
        INFO(id);
        const json p = fulcrum::requests::plant_json(*fulcrum::core::make_plant(id));
        const json& d = p.at("default_design");
        const json lqr = fulcrum::requests::design({{"plant", id}, {"method", "lqr"}, {"Q_diag", d.at("Q_diag")}, {"R", d.at("R")}});
        CHECK(lqr.at("K").size() == 1);
        for (const auto& s : lqr.at("closed_loop_poles")) CHECK(s.at(0).get<double>() < 0.0);  // [re, im], stable
        const json place = fulcrum::requests::design({{"plant", id}, {"method", "place"}, {"poles", d.at("poles")}});
        CHECK(place.at("K").size() == 1);
    }
}
