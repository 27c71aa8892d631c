#pragma once
// The verdicts of a plant's success checks on a run's metrics block (metrics_json.hpp):
//   [{"id", "label", "metric", "threshold", "unit", "source",
//     "pass": true | false, "value": number | null, "detail": "t_b = 1.849 s" | "undefined: ..."}]
// A check passes when its metric is defined and below the threshold; an undefined metric
// fails with the metric's reason. The metrics a check can name:
//   "balance_time_s", "deviation_index"  the block's own values;
//   "limits.<state>"                      max |state| after t_b in degrees (limits.<state>.max_abs_deg);
//   "spread.<signal>.<mean|rms4|rms6>"    a steady-state spread, in degrees when unit is "deg"
//                                         (the spreads are in the signal's unit, radians);
//   "stays_balanced"                      after_balance.time_out_of_band_s: passes when it is at
//                                         most the threshold [s] and the signal is in the band
//                                         at the run's end.
// The run's verdict, one for all its checks:
//   {"result": "pass" | "fail" | "none", "failed": [check ids], "text": "..."}
// "none" when there are no checks (an imported run).
#include <nlohmann/json.hpp>
#include <vector>

#include "core/plants/plant.hpp"

namespace fulcrum::requests {

nlohmann::json evaluate_checks(const std::vector<core::SuccessCheck>& checks, const nlohmann::json& metrics);
nlohmann::json verdict_json(const nlohmann::json& evaluated_checks);

}  // namespace fulcrum::requests
