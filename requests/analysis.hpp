#pragma once
// The "analysis" block of a design request and response (docs/cli.md, "fulcrum design",
// "analysis"): what the designed loop does before it runs, from core/control/frequency.hpp
// and core/control/loop_analysis.hpp.
//
// request (every field optional; "analysis": {} takes the defaults):
//   {"x0": [...], "saturation_v": 6 | null, "duration_s": 5, "dt_s": 0.001,
//    "balanced_state": "theta" | 1, "band": 0.05, "k_max": 10,
//    "step": {"state": "x_c" | 0, "size": 1} | null}
// response: {"domain", "Ts", "margins" (single input) | null with "margins_reason", "bode",
//   "root_locus", "damping", "preview", "step"}
#include <Eigen/Dense>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "requests/limits.hpp"

namespace fulcrum::requests {

// What the design knows that the analysis' defaults come from.
struct AnalysisContext {
    Eigen::MatrixXd A, B, K;   // the loop as designed: continuous (Ts = 0) or discrete
    double Ts = 0.0;
    std::vector<std::string> states;              // state names (x0, x1, ... without a plant)
    Eigen::VectorXd x_op;                         // the operating point (x0 is taken relative to it)
    std::optional<Eigen::VectorXd> default_x0;    // the plant's default start
    std::optional<double> default_saturation_v;   // the plant's default limit
    Eigen::Index default_balanced = 0;            // the plant's balanced signal
};

// The analysis of the designed loop; every bad field a RequestError naming
// "analysis.<field>". Throws only RequestError.
nlohmann::json analysis_from_json(const nlohmann::json& spec, const AnalysisContext& ctx, const Limits& limits = {});

}  // namespace fulcrum::requests
