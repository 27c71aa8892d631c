#include "requests/plant_request.hpp"

#include <cmath>

#include "core/control/analysis.hpp"
#include "core/plants/plant_registry.hpp"
#include "requests/design.hpp"
#include "requests/json_io.hpp"

namespace fulcrum::requests {

namespace {

nlohmann::json poles_json(const std::vector<std::complex<double>>& poles) {
    nlohmann::json out = nlohmann::json::array();
    for (const auto& p : poles) out.push_back({p.real(), p.imag()});
    return out;
}

std::vector<double> values(const Eigen::VectorXd& v) { return std::vector<double>(v.data(), v.data() + v.size()); }

std::string known_plants() {
    std::string known;
    for (const auto& k : core::plant_ids()) known += (known.empty() ? "" : ", ") + k;
    return known;
}

}  // namespace

std::unique_ptr<core::Plant> plant_from_json(const nlohmann::json& req) {
    return as_request_error([&] {
        if (!req.is_object() || !req.contains("plant"))
            throw RequestError("plant", "plant is required: one of " + known_plants(), "missing");
        if (!req["plant"].is_string())
            throw RequestError("plant", "plant must be a string, one of " + known_plants() + "; got " +
                                            json_type(req["plant"]),
                               "value");
        const std::string set = string_in(req, "parameter_set", "", "parameter_set");
        std::unique_ptr<core::Plant> plant;
        try {
            plant = core::make_plant(req["plant"].get<std::string>(), set);
        } catch (const core::Error& e) {
            throw RequestError(e.field(), e.what(), error_kind(e));
        }
        if (req.contains("params") && !req["params"].is_null()) {
            if (!req["params"].is_object())
                throw RequestError("params", "params must be an object of parameter overrides, e.g. {\"m_c\": 0.8}; got " +
                                                 json_type(req["params"]),
                                   "value");
            for (const auto& item : req["params"].items()) {
                const std::string field = "params." + item.key();
                const double v = number_from_json(item.value(), field);
                if (!std::isfinite(v)) throw RequestError(field, field + " must be finite", "non_finite");
                try {
                    plant->set_parameter(item.key(), v);
                } catch (const core::Error& e) {
                    throw RequestError(field, e.what(), error_kind(e));
                }
            }
            // Each value may be in its domain and the set still overflow the model (a 1e-300
            // inertia divides): every linearization the plant offers must be finite.
            for (const auto& op : plant->operating_points()) {
                const core::StateSpace lin =
                    plant->linearize(plant->operating_point(op), Eigen::VectorXd::Zero(plant->m()));
                if (!lin.A.allFinite() || !lin.B.allFinite())
                    throw RequestError("params", "with these params the " + plant->id() +
                                                     "'s model is not finite (its linearization at \"" + op +
                                                     "\"); check the magnitudes",
                                       "non_finite");
            }
        }
        return plant;
    });
}

std::map<std::string, double> check_limits_deg(const core::Plant& plant) {
    std::map<std::string, double> out;
    for (const auto& [name, deg] : core::limit_checks_deg(plant.facts())) out[name] = deg;
    return out;
}

nlohmann::json plant_json(const core::Plant& p) {
    const core::PlantFacts f = p.facts();
    const auto names = p.state_names();
    nlohmann::json params = nlohmann::json::array();
    for (const auto& q : p.parameters())
        params.push_back({{"name", q.name}, {"value", q.value}, {"unit", q.unit}, {"description", q.description}});
    nlohmann::json wrapped = nlohmann::json::array();
    for (auto i : f.wrapped_states) wrapped.push_back(names[static_cast<std::size_t>(i)]);
    nlohmann::json swing = {{"available", f.swing_up}};
    if (!f.swing_up) swing["reason"] = f.swing_up_reason;
    nlohmann::json presets = nlohmann::json::array();
    for (const auto& s : f.presets)
        presets.push_back({{"id", s.id}, {"label", s.label}, {"title", s.title}, {"x0", values(s.x0)}});
    nlohmann::json checks = nlohmann::json::array();
    for (const auto& c : f.checks)
        checks.push_back({{"id", c.id},
                          {"label", c.label},
                          {"metric", c.metric},
                          {"threshold", c.threshold},
                          {"unit", c.unit},
                          {"source", c.source}});
    nlohmann::json design = {{"poles", poles_json(f.default_poles)},
                             {"Q_diag", values(f.default_Q_diag)},
                             {"R", f.default_R},
                             {"observer_poles", poles_json(f.default_observer_poles)}};
    nlohmann::json inputs = nlohmann::json::array();
    for (Eigen::Index j = 0; j < p.m(); ++j) inputs.push_back("V");
    nlohmann::json out = {{"id", p.id()},
                          {"name", p.name()},
                          {"states", names},
                          {"units", p.state_units()},
                          {"inputs", inputs},
                          {"balanced_signal", p.balanced_signal()},
                          {"parameters", params},
                          {"limits", {{"saturation_v", p.default_saturation_v()}}},
                          {"operating_points", p.operating_points()},
                          {"wrapped_states", wrapped},
                          {"catch", {{"applies", f.catch_applies}, {"default_deg", f.default_catch_deg}}},
                          {"swing_up", swing},
                          {"default_design", design},
                          {"presets", presets},
                          {"checks", checks},
                          {"default", p.id() == core::default_plant_id()}};
    if (!f.schematic.empty()) out["schematic"] = f.schematic;
    // What an identification can use: the measured states (an import's outputs), and whether
    // parameters can be fitted (a sensitivity model) or only validated.
    nlohmann::json measured = nlohmann::json::array();
    for (Eigen::Index s : p.measured_states()) measured.push_back(names[static_cast<std::size_t>(s)]);
    out["measured"] = measured;
    const std::string no_fit = p.sensitivity_unsupported();
    out["identification"] = {{"fit", no_fit.empty()}, {"reason", no_fit}};
    // The rigs a run of this plant may use besides the simulator, and their safety envelope.
    nlohmann::json envelope = nlohmann::json::object();
    for (const auto& [state, deg] : f.safety_envelope_deg) envelope[state] = deg;
    out["drivers"] = f.drivers;
    out["safety_envelope_deg"] = envelope;
    // Where each state may start (a start outside is refused naming x0[i]).
    nlohmann::json ranges = nlohmann::json::array();
    for (const auto& r : f.start_ranges)
        ranges.push_back({{"state", names[static_cast<std::size_t>(r.state)]}, {"min", r.min}, {"max", r.max}, {"what", r.what}});
    out["start_ranges"] = ranges;
    return out;
}

namespace {

nlohmann::json plant_detail_checked(const core::Plant& p) {
    nlohmann::json out = plant_json(p);
    nlohmann::json lin = nlohmann::json::object();
    for (const auto& op : p.operating_points()) {
        const Eigen::VectorXd x0 = p.operating_point(op);
        const Eigen::VectorXd u0 = Eigen::VectorXd::Zero(p.m());
        const core::StateSpace ss = p.linearize(x0, u0);
        lin[op] = {{"x0", values(x0)},
                   {"u0", values(u0)},
                   {"A", to_json(ss.A)},
                   {"B", to_json(ss.B)},
                   {"open_loop_poles", poles_to_json(core::poles(ss.A))},
                   {"controllable", core::is_controllable(ss.A, ss.B)},
                   {"ctrb_rank", core::rank(core::ctrb(ss.A, ss.B))}};
    }
    out["linearization"] = lin;
    return out;
}

}  // namespace

nlohmann::json plant_detail_json(const core::Plant& p) {
    return as_request_error([&] { return plant_detail_checked(p); });
}

}  // namespace fulcrum::requests
