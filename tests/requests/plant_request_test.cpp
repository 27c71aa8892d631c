#include "requests/plant_request.hpp"

#include <catch2/catch.hpp>
#include <cmath>

#include "core/plants/plant_registry.hpp"
#include "requests/checks_json.hpp"
#include "requests/design.hpp"
#include "requests/run_request.hpp"
#include "support/test_plant.hpp"

using fulcrum::requests::RequestError;
using nlohmann::json;
using Catch::Matchers::Contains;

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
    CHECK(qube["checks"][1]["metric"] == "limits.pendulum");
    CHECK(qube["checks"][1]["threshold"] == 3.0);  // seed 001, 6.2
    const json furuta = fulcrum::requests::plant_json(*fulcrum::core::make_plant("furuta"));
    CHECK_THAT(furuta["swing_up"]["reason"].get<std::string>(), Contains("L_r"));
    CHECK(fulcrum::requests::check_limits_deg(*fulcrum::core::make_plant("furuta")) ==
          std::map<std::string, double>{{"arm", 30.0}, {"pendulum", 3.0}});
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
