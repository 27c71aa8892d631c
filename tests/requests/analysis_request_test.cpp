// The "analysis" block of a design request (requests/analysis.hpp): the plant's defaults (seed
// 000's start, the 6 V limit, theta balanced), the analysis of a lqrd design on its discrete
// model, and every bad field refused naming it.
#include <catch2/catch.hpp>

#include <cmath>

#include "requests/design.hpp"
#include "support/seed_values.hpp"

using fulcrum::requests::RequestError;
using nlohmann::json;

namespace {

json sfc2() {
    const auto& s = fulcrum::test::seed_values()["seesaw"];
    return {{"plant", "seesaw"}, {"method", "place"}, {"poles", s["place"][1]["poles"]}};
}

std::string refused_field(json req) {
    try {
        fulcrum::requests::design(req);
    } catch (const RequestError& e) {
        return e.field();
    }
    return "no error";
}

}  // namespace

TEST_CASE("a design without analysis has no analysis block", "[analysis]") {
    CHECK_FALSE(fulcrum::requests::design(sfc2()).contains("analysis"));
}

TEST_CASE("analysis {} on the seesaw previews SFC2 from the seed start against 6 V", "[analysis]") {
    const auto& s = fulcrum::test::seed_values()["seesaw"];
    json req = sfc2();
    req["analysis"] = json::object();
    const json a = fulcrum::requests::design(req)["analysis"];
    CHECK(a["domain"] == "continuous");
    const json& p = a["preview"];
    REQUIRE(p.is_object());
    for (int i = 0; i < 4; ++i) CHECK(p["x0"][i].get<double>() == s["initial_state"][i].get<double>());
    CHECK(p["balanced_state"] == "theta");
    CHECK(p["saturation_v"] == 6.0);
    CHECK(p["exceeds_saturation"] == true);
    // The issue's figure: about 264 V (the seed's K times the seed's start, at t = 0).
    CHECK(std::abs(p["peak_abs_u_v"].get<double>() - 264.0) < 0.5);
    CHECK(p["samples"] == 5001);
    CHECK(p["points"].get<int>() <= 1001);
    CHECK(p["t"].size() == p["x"]["theta"].size());
    CHECK(p["u"][0].size() == p["t"].size());
    // Damping of the placed real poles -7, -9, -10, -11: zeta = 1, w_n = |s|.
    REQUIRE(a["damping"].size() == 4);
    for (const auto& d : a["damping"]) {
        CHECK(std::abs(d["damping_ratio"].get<double>() - 1.0) < 1e-9);
        CHECK(std::abs(d["natural_frequency_rad_s"].get<double>() + d["pole"][0].get<double>()) < 1e-9);
    }
    // The locus at k = 1 is the design.
    const json& rl = a["root_locus"];
    CHECK(rl["k"][rl["design_index"].get<std::size_t>()] == 1.0);
    CHECK(a["margins"]["closed_loop_stable"] == true);
    CHECK(a["step"]["state"] == "x_c");
}

TEST_CASE("analysis of an lqrd design is on its discrete model", "[analysis]") {
    json req = {{"plant", "seesaw"}, {"method", "lqrd"}, {"Q_diag", {2000, 6000, 0, 0}}, {"R", 10}, {"Ts", 0.01},
                {"analysis", {{"saturation_v", nullptr}, {"step", nullptr}}}};
    const json a = fulcrum::requests::design(req)["analysis"];
    CHECK(a["domain"] == "discrete");
    CHECK(a["Ts"] == 0.01);
    CHECK(a["root_locus"]["plane"] == "z");
    CHECK(a["bode"]["w_rad_s"].back().get<double>() == Approx(3.14159265358979 / 0.01).epsilon(1e-12));
    CHECK(a["preview"]["dt_s"] == 0.01);
    CHECK(a["preview"]["samples"] == 501);
    CHECK(a["preview"]["saturation_v"].is_null());
    CHECK(a["preview"]["exceeds_saturation"] == false);
    CHECK(a["step"].is_null());
}

TEST_CASE("a model without a plant has no default start: no preview, and x0 by the user", "[analysis]") {
    json req = {{"model", {{"A", {{0, 1}, {0, 0}}}, {"B", {{0}, {1}}}, {"states", {"p", "v"}}}},
                {"method", "place"}, {"poles", {-1, -2}}, {"analysis", json::object()}};
    json a = fulcrum::requests::design(req)["analysis"];
    CHECK(a["preview"].is_null());
    CHECK(a["preview_reason"].get<std::string>().find("analysis.x0") != std::string::npos);
    req["analysis"] = {{"x0", {1, 0}}, {"balanced_state", "p"}};
    a = fulcrum::requests::design(req)["analysis"];
    CHECK(a["preview"]["balanced_state"] == "p");
    // K = [2 3] on 1/s^2 from p = 1: u(0) = -2.
    CHECK(a["preview"]["peak_abs_u_v"] == Approx(2.0).epsilon(1e-12));
}

TEST_CASE("every bad analysis field is refused naming it", "[analysis]") {
    auto with = [](json a) {
        json r = sfc2();
        r["analysis"] = std::move(a);
        return r;
    };
    CHECK(refused_field(with(json::array())) == "analysis");
    CHECK(refused_field(with({{"x0s", 1}})) == "analysis.x0s");
    CHECK(refused_field(with({{"x0", {1, 2}}})) == "analysis.x0");
    CHECK(refused_field(with({{"x0", "seed"}})) == "analysis.x0");
    CHECK(refused_field(with({{"saturation_v", -6}})) == "analysis.saturation_v");
    CHECK(refused_field(with({{"saturation_v", "6"}})) == "analysis.saturation_v");
    CHECK(refused_field(with({{"duration_s", 0}})) == "analysis.duration_s");
    CHECK(refused_field(with({{"duration_s", 1000}})) == "analysis.duration_s");
    CHECK(refused_field(with({{"dt_s", 0}})) == "analysis.dt_s");
    CHECK(refused_field(with({{"duration_s", 60}, {"dt_s", 1e-5}})) == "analysis.dt_s");
    CHECK(refused_field(with({{"band", 0}})) == "analysis.band");
    CHECK(refused_field(with({{"k_max", 0.5}})) == "analysis.k_max");
    CHECK(refused_field(with({{"balanced_state", "phi"}})) == "analysis.balanced_state");
    CHECK(refused_field(with({{"balanced_state", 4}})) == "analysis.balanced_state");
    CHECK(refused_field(with({{"step", 1}})) == "analysis.step");
    CHECK(refused_field(with({{"step", {{"state", "cart"}}}})) == "analysis.step.state");
    CHECK(refused_field(with({{"step", {{"size", 0}}}})) == "analysis.step.size");
    CHECK(refused_field(with({{"step", {{"sizes", 1}}}})) == "analysis.step.sizes");
    json delayed = {{"plant", "seesaw"}, {"method", "lqrd"}, {"Q_diag", {2000, 6000, 0, 0}}, {"R", 10},
                    {"Ts", 0.01}, {"input_delay_samples", 1}, {"analysis", json::object()}};
    CHECK(refused_field(delayed) == "analysis");
}
