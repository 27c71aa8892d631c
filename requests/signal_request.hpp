#pragma once
// A test signal read from JSON (core/runtime/excitation.hpp), for controller.references and
// controller.excitation (docs/cli.md, `fulcrum simulate`):
//   {"shape": "step" | "square" | "sine" | "chirp" | "prbs", "amplitude": 1, "offset": 0,
//    "t_start_s": 0, "duration_s": 10,           0 before t_start_s and after t_start_s + duration_s
//    "period_s": 2,                               square, sine
//    "f0_hz": 0.1, "f1_hz": 10, "sweep_s": 20, "sweep": "linear" | "log",   chirp
//    "band_hz": [0.1, 10], "seed": 1}             prbs
// Errors name the field ("controller.excitation.band_hz") and the reason.
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/runtime/excitation.hpp"

namespace fulcrum::requests {

// `extra_keys`: the caller's own keys allowed beside the signal's ("state" for a reference).
// `default_shape` when "shape" is absent; `allow_step` false refuses a step (an input's
// excitation is a test signal, not a constant).
core::Excitation signal_from_json(const nlohmann::json& j, const std::string& field, const std::vector<std::string>& extra_keys,
                                  const std::string& default_shape, bool allow_step);

// The signal's description as it would be read back (for a run's stored design).
nlohmann::json signal_json(const core::Excitation& e);

}  // namespace fulcrum::requests
