#pragma once
// The verdicts of a plant's success checks on a run's metrics block (metrics_json.hpp):
//   [{"id", "label", "metric", "threshold", "unit", "source",
//     "pass": true | false, "value": number | null, "detail": "t_b = 1.849 s" | "undefined: ..."}]
// A check passes when its metric is defined and below the threshold; an undefined metric
// fails with the metric's reason. metric "limits.<state>" reads max |state| after t_b in
// degrees (metrics.limits.<state>.max_abs_deg).
#include <nlohmann/json.hpp>
#include <vector>

#include "core/plants/plant.hpp"

namespace fulcrum::requests {

nlohmann::json evaluate_checks(const std::vector<core::SuccessCheck>& checks, const nlohmann::json& metrics);

}  // namespace fulcrum::requests
