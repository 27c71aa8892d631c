#pragma once
// The run-metrics block printed by `fulcrum simulate` and `fulcrum metrics` (and stored with
// every run): balance time, deviation index, max |.| after balance, spreads of every signal,
// optional limit checks. Definitions: core/metrics/metrics.hpp (shared/REFERENCE.md).
//
// {"signal": "theta", "band": 0.05, "window_s": 10,
//  "balance_time_s": 1.78 | null, "deviation_index": 0.0012 | null,
//  "max_abs_after_balance": 0.04 | null,
//  "spread_window_s": [t_b, t_end] | null,
//  "spread": {"<signal>": {"mean": .., "rms4": .., "rms6": ..}, ...},
//  "limits": {"<signal>": {"limit": .., "limit_deg": .., "max_abs": .., "max_abs_deg": ..,
//                          "pass": true | false | null}, ...},      (only when limits are given)
//  "reasons": {"deviation_index": "...", "spread.u": "...", "limits.arm": "...", ...}}
//
// Every undefined value is null and has an entry in "reasons" under its key ("spread.<signal>"
// for a signal's three spreads, "limits.<signal>" for a limit check). The spreads and limit
// checks are over the samples from t_b to the end of the run; no t_b makes them undefined.
#include <Eigen/Dense>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "core/metrics/metrics.hpp"

namespace fulcrum::requests {

struct RunMetricsOptions {
    double band = 0.05;      // t_b band, units of the balanced signal
    double window_s = 10.0;  // I_p window, seconds
    // max |signal| after t_b <= limit: limits in the signal's own units, limits_deg in degrees
    // for signals in radians (seed 001: arm 30 deg, pendulum 3 deg).
    std::map<std::string, double> limits;
    std::map<std::string, double> limits_deg;
};

// `signals` maps names to sample vectors of t's length (states and u). Throws
// core::DimensionError / NonFiniteError / ValueError for bad samples (field "t" or the signal's
// name), ValueError "band" / "window_s" / "limits", and RequestError("signal") when
// `balanced_signal` is not one of `signals`, RequestError("limits") for a limit on an unknown one.
nlohmann::json run_metrics_json(const core::SignalRef& t, const std::map<std::string, Eigen::VectorXd>& signals,
                                const std::string& balanced_signal, const RunMetricsOptions& options = {});

}  // namespace fulcrum::requests
