#pragma once
// "controller": {"swing_up": {"k_e": ..., "a_max": ..., ...}} of the simulate spec: the swing-up
// settings, with defaults derived from the plant's parameters (see core/runtime/swing_up.hpp).
#include <nlohmann/json.hpp>

#include "core/plants/plant.hpp"
#include "core/runtime/swing_up.hpp"

namespace fulcrum::requests {

// Throws RequestError naming "controller.swing_up.<field>".
core::SwingUpConfig swing_up_from_json(const nlohmann::json& swing_up, const core::Plant& plant);

}  // namespace fulcrum::requests
