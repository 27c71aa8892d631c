#include "requests/rig_request.hpp"

#include <cmath>

#include "requests/design.hpp"
#include "requests/json_io.hpp"

namespace fulcrum::requests {

double number_in(const nlohmann::json& j, const std::string& key, double fallback, const std::string& field) {
    if (!j.contains(key) || j[key].is_null()) return fallback;
    const double v = number_from_json(j[key], field);
    if (!std::isfinite(v)) throw RequestError(field, field + " must be finite", "non_finite");
    return v;
}

Eigen::Index state_index(const core::Plant& plant, const nlohmann::json& j, const std::string& field) {
    const auto names = plant.state_names();
    if (j.is_string()) {
        for (std::size_t i = 0; i < names.size(); ++i)
            if (names[i] == j.get<std::string>()) return static_cast<Eigen::Index>(i);
    }
    std::string list;
    for (const auto& n : names) list += (list.empty() ? "" : ", ") + n;
    throw RequestError(field, field + " must name a state of the " + plant.id() + ": " + list, "value");
}

namespace {

core::Disturbance disturbance_from_json(const nlohmann::json& dj, const core::Plant& plant, const std::string& f) {
    if (!dj.is_object()) throw RequestError(f, f + " must be an object", "value");
    reject_unknown_keys(dj, {"type", "t_s", "magnitude", "state"}, f);
    core::Disturbance d;
    const std::string type = dj.value("type", "input_step");
    if (type == "input_step") d.kind = core::Disturbance::Kind::input_step;
    else if (type == "input_impulse") d.kind = core::Disturbance::Kind::input_impulse;
    else if (type == "state_kick") d.kind = core::Disturbance::Kind::state_kick;
    else throw RequestError(f + ".type", "type must be input_step, input_impulse or state_kick", "value");
    d.t_s = number_in(dj, "t_s", 0, f + ".t_s");
    d.magnitude = number_in(dj, "magnitude", 0, f + ".magnitude");
    if (d.kind == core::Disturbance::Kind::state_kick) {
        if (!dj.contains("state")) throw RequestError(f + ".state", "a state_kick names its state", "missing");
        d.state = state_index(plant, dj["state"], f + ".state");
    }
    return d;
}

}  // namespace

core::SimulatedRigConfig rig_config_from_json(const nlohmann::json& req, const core::Plant& plant,
                                              const Eigen::VectorXd& x_op, const Eigen::VectorXd& u_op) {
    core::SimulatedRigConfig rc;
    const std::string model = req.value("model", "nonlinear");
    if (model == "linear") {
        rc.integrator = core::Integrator::linear;
    } else if (model == "nonlinear") {
        const std::string integ =
            req.contains("integrator") && req["integrator"].is_string() ? req["integrator"].get<std::string>() : "rk4";
        if (req.contains("integrator") && !req["integrator"].is_string())
            throw RequestError("integrator", "integrator must be \"rk4\" or \"dopri5\"", "value");
        if (integ == "rk4") rc.integrator = core::Integrator::rk4;
        else if (integ == "dopri5") rc.integrator = core::Integrator::dopri5;
        else throw RequestError("integrator", "integrator must be \"rk4\" or \"dopri5\"", "value");
    } else {
        throw RequestError("model", "model must be \"nonlinear\" or \"linear\", got \"" + model + "\"", "value");
    }
    rc.substeps = static_cast<int>(number_in(req, "substeps", 1, "substeps"));
    rc.rtol = number_in(req, "rtol", 1e-9, "rtol");
    rc.x_op = x_op;
    rc.u_op = u_op;

    const nlohmann::json s = req.value("sensors", nlohmann::json::object());
    reject_unknown_keys(s, {"quantize", "ideal", "noise_std"}, "sensors");
    rc.ideal_sensors = s.value("ideal", false);
    rc.quantize = s.value("quantize", true) && !rc.ideal_sensors;
    if (s.contains("noise_std")) rc.noise_std = vector_from_json(s["noise_std"], "sensors.noise_std");
    const nlohmann::json a = req.value("actuator", nlohmann::json::object());
    reject_unknown_keys(a, {"saturation_v"}, "actuator");
    if (!a.contains("saturation_v")) {
        rc.saturation_v = plant.default_saturation_v();
    } else if (!a["saturation_v"].is_null()) {
        const double sat = number_in(a, "saturation_v", 0, "actuator.saturation_v");
        if (!(sat > 0)) throw RequestError("actuator.saturation_v", "saturation_v must be > 0 V (or null: none)", "value");
        rc.saturation_v = sat;
    }
    rc.seed = static_cast<unsigned>(number_in(req, "seed", 1, "seed"));
    if (req.contains("disturbances")) {
        if (!req["disturbances"].is_array()) throw RequestError("disturbances", "disturbances must be a list", "value");
        for (std::size_t i = 0; i < req["disturbances"].size(); ++i)
            rc.disturbances.push_back(
                disturbance_from_json(req["disturbances"][i], plant, "disturbances[" + std::to_string(i) + "]"));
    }
    return rc;
}

Eigen::VectorXd x0_from_json(const nlohmann::json& req, const core::Plant& plant, const Eigen::VectorXd& x_op) {
    if (!req.contains("x0")) return x_op;
    const Eigen::VectorXd x0 = vector_from_json(req["x0"], "x0");
    if (x0.size() != plant.n()) {
        std::string names;
        for (const auto& nm : plant.state_names()) names += (names.empty() ? "" : ", ") + nm;
        throw RequestError("x0", "x0 has " + std::to_string(x0.size()) + " entries but the " + plant.id() + " has " +
                                     std::to_string(plant.n()) + " states: " + names,
                           "dimension");
    }
    return x0;
}

}  // namespace fulcrum::requests
