// Every field of a valid spec, and every field inside it, replaced in turn by a value of each
// JSON type: the request layer must answer with a result or a RequestError naming that field
// (or the object holding it, or a field inside it), never another exception.
#include <catch2/catch.hpp>

#include <functional>
#include <string>
#include <vector>

#include "requests/design.hpp"
#include "requests/plant_request.hpp"
#include "requests/run_request.hpp"
#include "support/seed_values.hpp"

using fulcrum::requests::RequestError;
using nlohmann::json;

namespace {

// The values an attacker tries: every JSON type, an empty and a one-element container, a
// number at the edge of the double range.
const std::vector<json>& wrong_values() {
    static const std::vector<json> values = {nullptr, true, 5, -1e308, "x", json::array(), json::array({1}),
                                             json::object(), json{{"a", 1}}};
    return values;
}

struct Site {
    json::json_pointer where;
    std::string field;  // as the request layer names it: "controller.Q_diag[0]"
};

void collect(const json& j, const json::json_pointer& where, const std::string& field, std::vector<Site>& out) {
    if (j.is_object()) {
        for (const auto& item : j.items()) {
            const json::json_pointer p = where / item.key();
            const std::string f = field.empty() ? item.key() : field + "." + item.key();
            out.push_back({p, f});
            collect(item.value(), p, f, out);
        }
    } else if (j.is_array()) {
        for (std::size_t i = 0; i < j.size(); ++i) {
            const json::json_pointer p = where / i;
            const std::string f = field + "[" + std::to_string(i) + "]";
            out.push_back({p, f});
            collect(j[i], p, f, out);
        }
    }
}

// a is b, or a path above b ("controller" above "controller.Q_diag[0]").
bool at_or_above(const std::string& a, const std::string& b) {
    if (a == b) return true;
    return b.size() > a.size() && b.compare(0, a.size(), a) == 0 && (b[a.size()] == '.' || b[a.size()] == '[');
}

// The checks that relate two fields of one object: changing the first may be refused naming
// the second (D's rows are C's; the sensors measured with ideal set are the noise_std count;
// a Tustin prewarp must be below pi / Ts).
bool related_pair(const std::string& changed, const std::string& named, const std::string& kind) {
    static const std::vector<std::pair<std::string, std::string>> pairs = {
        {"model.C", "model.D"}, {"sensors.ideal", "sensors.noise_std"}, {"Ts", "prewarp_rad_s"}};
    for (const auto& [a, b] : pairs)
        if (at_or_above(a, changed) && named == b && (kind == "dimension" || kind == "value")) return true;
    return false;
}

// Runs `call` on every mutation of `base`; returns how many were refused.
int sweep(const json& base, const std::function<void(const json&)>& call) {
    INFO("base spec " << base.dump());
    REQUIRE_NOTHROW(call(base));
    std::vector<Site> sites;
    collect(base, json::json_pointer(), "", sites);
    REQUIRE(sites.size() >= 2);
    int refused = 0;
    for (const Site& site : sites) {
        for (const json& value : wrong_values()) {
            json spec = base;
            spec[site.where] = value;
            INFO(site.field << " = " << value.dump());
            try {
                call(spec);
            } catch (const RequestError& e) {
                ++refused;
                INFO("error: field \"" << e.field() << "\", kind " << e.kind() << ": " << e.what());
                CHECK(!e.field().empty());
                CHECK((at_or_above(e.field(), site.field) || at_or_above(site.field, e.field()) ||
                       related_pair(site.field, e.field(), e.kind())));
                CHECK(e.kind() != "internal");
            } catch (const std::exception& e) {
                FAIL("not a RequestError: " << e.what());
            }
        }
    }
    return refused;
}

void run_spec(const json& spec) { (void)fulcrum::requests::prepare_run(spec); }
void design_spec(const json& spec) { (void)fulcrum::requests::design(spec); }
void c2d_spec(const json& spec) { (void)fulcrum::requests::c2d(spec); }
void plant_spec(const json& spec) {
    (void)fulcrum::requests::plant_detail_json(*fulcrum::requests::plant_from_json(spec));
}

const json& seed() { return fulcrum::test::seed_values(); }

json seesaw_model() {
    const auto& s = seed()["seesaw"];
    return {{"A", s["A"]}, {"B", s["B"]}};
}

}  // namespace

TEST_CASE("type confusion: the attacker's examples name their field", "[requests][types]") {
    const json base = {{"plant", "seesaw"}, {"controller", {{"method", "lqr"}, {"Q_diag", {2000, 6000, 0, 0}}, {"R", 10}}}};
    REQUIRE_NOTHROW(run_spec(base));
    const auto field_of = [&](const std::string& pointer, const json& value) {
        json spec = base;
        spec[json::json_pointer(pointer)] = value;
        try {
            run_spec(spec);
        } catch (const RequestError& e) {
            return e.field();
        }
        return std::string("<no RequestError>");
    };
    CHECK(field_of("/realtime", "yes") == "realtime");
    CHECK(field_of("/model", 5) == "model");
    CHECK(field_of("/integrator", 5) == "integrator");
    CHECK(field_of("/sensors", json::array()) == "sensors");
    CHECK(field_of("/sensors", json::array({1})) == "sensors");
    CHECK(field_of("/sensors/ideal", "yes") == "sensors.ideal");
    CHECK(field_of("/actuator", "x") == "actuator");
    CHECK(field_of("/controller/method", nullptr) == "controller.method");
    CHECK(field_of("/controller/estimator", "luenberger") == "controller.estimator");
    CHECK(field_of("/controller/estimator", json{{"type", 5}}) == "controller.estimator.type");
    CHECK(field_of("/controller/operating_point", 5) == "controller.operating_point");
    CHECK(field_of("/metrics", 5) == "metrics");
    CHECK(field_of("/metrics", json::array({1})) == "metrics");
    CHECK(field_of("/metrics/signal", 5) == "metrics.signal");
    CHECK(field_of("/disturbances", json::array({1})) == "disturbances[0]");
    CHECK(field_of("/name", 5) == "name");
    CHECK(field_of("/parameter_set", 5) == "parameter_set");
    CHECK(field_of("/plant", 5) == "plant");
}

TEST_CASE("type confusion: every field of run specs, replaced by every JSON type", "[requests][types]") {
    const auto& s = seed()["seesaw"];
    SECTION("seesaw: dopri5, noise, disturbances, metrics, an LQR design with a high-pass estimate") {
        const json base = {
            {"name", "seesaw"},
            {"description", "every field"},
            {"plant", "seesaw"},
            {"params", {{"m_c", 0.57}}},
            {"model", "nonlinear"},
            {"integrator", "dopri5"},
            {"rtol", 1e-8},
            {"substeps", 2},
            {"duration_s", 1},
            {"dt_s", 0.001},
            {"x0", s["initial_state"]},
            {"controller",
             {{"method", "lqr"},
              {"Q_diag", {2000, 6000, 0, 0}},
              {"R", 10},
              {"operating_point", "upright"},
              {"catch_deg", 0},
              {"estimator", {{"type", "high_pass"}, {"cutoff_rad_s", 50}}}}},
            {"actuator", {{"saturation_v", 6}}},
            {"sensors", {{"quantize", true}, {"ideal", false}, {"noise_std", {1e-5, 1e-4}}}},
            {"seed", 3},
            {"disturbances",
             {{{"type", "input_step"}, {"t_s", 0.5}, {"magnitude", 0.1}},
              {{"type", "state_kick"}, {"state", "theta_dot"}, {"t_s", 0.2}, {"magnitude", 0.1}}}},
            {"metrics", {{"signal", "theta"}, {"band", 0.05}, {"window_s", 0.5}, {"limits_deg", {{"theta", 30}}}}},
            {"realtime", false},
            {"overrun_stop", 0}};
        CHECK(sweep(base, run_spec) > 100);
    }
    SECTION("furuta: a given K, a Kalman filter, a reference, a linear model") {
        const auto& f = seed()["furuta"];
        const json base = {{"plant", "furuta"},
                           {"model", "linear"},
                           {"duration_s", 1},
                           {"x0", {0, 0.03, 0, 0}},
                           {"controller",
                            {{"K", f["lqr"][0]["K"]},
                             {"estimator", {{"type", "kalman"}, {"Qn_diag", {1e-10, 1e-10, 1e-4, 1e-4}}, {"Rn_diag", {1e-6, 1e-6}}}},
                             {"references",
                              {{{"state", "arm"}, {"shape", "square"}, {"amplitude", 0.1}, {"offset", 0},
                                {"t_start_s", 0}, {"period_s", 2}}}}}}};
        CHECK(sweep(base, run_spec) > 20);
    }
    SECTION("qube: swing-up with every setting, placement, a Luenberger observer") {
        const json base = {{"plant", "qube"},
                           {"parameter_set", "quanser"},
                           {"duration_s", 1},
                           {"x0", {0, 3.14, 0, 0}},
                           {"controller",
                            {{"method", "place"},
                             {"poles", {{-2.8, 2.856}, {-2.8, -2.856}, -30, -40}},
                             {"catch_deg", 5},
                             {"estimator", {{"type", "luenberger"}, {"poles", {-60, -70, -80, -90}}}},
                             {"swing_up",
                              {{"k_e", 1000}, {"a_max", 5}, {"energy_ratio", 1.1}, {"k_arm", 3}, {"k_arm_dot", 0.3},
                               {"release_deg", 30}, {"max_catch_speed", 0}, {"voltage", "linear"},
                               {"volts_per_accel", 0.5}, {"backemf_v_per_rad_s", 0.04}}}}}};
        CHECK(sweep(base, run_spec) > 20);
    }
    SECTION("seesaw: lqi on ideal sensors, then lqrd with Q, N and Ts, then K with K_i") {
        // (Not "estimator": {"type": "ideal"}: it needs sensors.ideal, in another object, and
        // is refused naming the estimator when the sensors change.)
        const json lqi = {{"plant", "seesaw"},
                          {"duration_s", 1},
                          {"sensors", {{"ideal", true}}},
                          {"controller",
                           {{"method", "lqi"},
                            {"integral_state", "x_c"},
                            {"Q_diag", {2000, 6000, 0, 0, 10}},
                            {"R", 10}}}};
        CHECK(sweep(lqi, run_spec) > 10);
        const json lqrd = {{"plant", "seesaw"},
                           {"duration_s", 1},
                           {"controller",
                            {{"method", "lqrd"},
                             {"Ts", 0.001},
                             {"Q", {{2000, 0, 0, 0}, {0, 6000, 0, 0}, {0, 0, 0, 0}, {0, 0, 0, 0}}},
                             {"R", {{10}}},
                             {"N", {{0}, {0}, {0}, {0}}},
                             {"estimator", {{"type", "finite_difference"}}}}}};
        CHECK(sweep(lqrd, run_spec) > 10);
        const json ki = {{"plant", "seesaw"},
                         {"duration_s", 1},
                         {"controller", {{"K", s["lqr"][0]["K"]}, {"integral_state", "x_c"}, {"K_i", -1}}}};
        CHECK(sweep(ki, run_spec) > 10);
    }
}

TEST_CASE("type confusion: every field of design specs, replaced by every JSON type", "[requests][types]") {
    const auto& s = seed()["seesaw"];
    SECTION("lqr on a model with labels (examples/seesaw_lqr1.json)") {
        json model = seesaw_model();
        model["states"] = {"x_c", "theta", "x_c_dot", "theta_dot"};
        model["inputs"] = {"V"};
        CHECK(sweep({{"name", "LQR1"}, {"model", model}, {"method", "lqr"}, {"Q_diag", {2000, 6000, 0, 0}}, {"R", 10}},
                    design_spec) > 50);
    }
    SECTION("place (examples/seesaw_sfc1.json)") {
        CHECK(sweep({{"model", seesaw_model()}, {"method", "place"},
                     {"poles", {-7, {-1.7025, 1.1532}, {-1.7025, -1.1532}, -13.5729}}},
                    design_spec) > 50);
    }
    SECTION("lqrd with Q, R and N matrices") {
        CHECK(sweep({{"model", {{"A", {{0, 1}, {2, 0}}}, {"B", {{0}, {1}}}}},
                     {"method", "lqrd"},
                     {"Ts", 0.01},
                     {"Q", {{1, 0}, {0, 1}}},
                     {"R", {{1}}},
                     {"N", {{0}, {0}}}},
                    design_spec) > 30);
    }
    SECTION("dlqr on a discrete model with C and D") {
        CHECK(sweep({{"model", {{"A", {{1, 0.01}, {0, 1}}}, {"B", {{0}, {0.01}}}, {"C", {{1, 0}}}, {"D", {{0}}}, {"Ts", 0.01}}},
                     {"Q_diag", {1, 1}},
                     {"R", 1}},
                    design_spec) > 30);
    }
    SECTION("a plant by name with a parameter set, params and an operating point") {
        CHECK(sweep({{"plant", "qube"},
                     {"parameter_set", "quanser"},
                     {"params", {{"m_p", 0.024}, {"L_r", 0.085}}},
                     {"operating_point", "upright"},
                     {"Q_diag", {5, 50, 0.1, 0.1}},
                     {"R", 1}},
                    design_spec) > 20);
    }
    (void)s;
}

TEST_CASE("type confusion: every field of c2d and plant specs, replaced by every JSON type", "[requests][types]") {
    const auto& f = seed()["furuta"];
    CHECK(sweep({{"name", "furuta"}, {"model", {{"A", f["A"]}, {"B", f["B"]}}}, {"Ts", 0.001}, {"method", "zoh"}},
                c2d_spec) > 50);
    CHECK(sweep({{"model", {{"A", {{0, 1}, {-4, -0.5}}}, {"B", {{0}, {1}}}, {"C", {{1, 0}}}, {"D", {{0}}}}},
                 {"Ts", 0.01},
                 {"method", "tustin"},
                 {"prewarp_rad_s", 2}},
                c2d_spec) > 30);
    CHECK(sweep({{"plant", "furuta"}, {"params", {{"m_p", 0.03}}}}, plant_spec) > 5);
    CHECK(sweep({{"plant", "qube"}, {"parameter_set", "default"}}, plant_spec) > 5);
}
