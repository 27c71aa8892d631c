#pragma once
// A plant as requests name it, and as the API describes it.
//   {"plant": "<id from GET /api/plants>", "parameter_set": "<name>", "params": {"<parameter>": value}}
// plant_json is what GET /api/plants lists: the plant's identity, states and units, parameters,
// and every fact it declares about itself (core/plants/plant.hpp, PlantFacts): wrapped states,
// catch range, swing-up support, default design, start presets, success checks, schematic.
#include <memory>
#include <nlohmann/json.hpp>

#include "core/plants/plant.hpp"

namespace fulcrum::requests {

// "plant" (+ "params", "parameter_set") -> the plant with its overrides; errors (RequestError
// only) name "plant", "parameter_set", "params.<name>", or "params" when the overrides make
// the model's linearization at one of its operating points non-finite.
std::unique_ptr<core::Plant> plant_from_json(const nlohmann::json& request);

// {id, name, states, units, inputs, balanced_signal, parameters, limits, operating_points,
//  wrapped_states, catch, swing_up, default_design, presets, checks, schematic, default}
nlohmann::json plant_json(const core::Plant& plant);
// plant_json plus "linearization" (RequestError only): {<operating point>: {x0, u0, A, B, open_loop_poles,
// controllable, ctrb_rank}}.
nlohmann::json plant_detail_json(const core::Plant& plant);

// The metric limits [deg] a plant's checks read ({"arm": 30, "pendulum": 3}).
std::map<std::string, double> check_limits_deg(const core::Plant& plant);

}  // namespace fulcrum::requests
