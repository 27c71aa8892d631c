#pragma once
// The controller of a run request:
//   "controller": {"K": [[...]]} | {"method": "lqr", "Q_diag" | "Q", "R", "N"} |
//                 {"method": "place", "poles"} | {"method": "lqi", "integral_state", ...},
//   plus "operating_point", "estimator": {"type", ...}, "catch_deg", "swing_up": {...},
//   "references": [...], "integral_state", "K_i", "input_delay_samples" (1: designed for an
//   input that acts one sample late, dlqr/lqrd; the gain on the held command is K_u), "K_u".
// The gain is designed on the plant's linearization at the operating point. What depends on
// the plant (wrapped states, swing-up support) comes from the plant's facts, never its id.
#include <Eigen/Dense>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>

#include "core/plants/plant.hpp"
#include "core/runtime/controller.hpp"
#include "requests/limits.hpp"

namespace fulcrum::requests {

struct ControllerPlan {
    std::unique_ptr<core::Controller> controller;
    Eigen::MatrixXd K;         // m x n, the state-feedback gain used
    Eigen::MatrixXd K_u;       // m x m on the held command (input delay compensation); empty: none
    nlohmann::json design;     // {"method", "closed_loop_poles", ("K_i")} when designed here; null for a given K
    bool has_catch = false;    // catch range or swing-up: the run reports when balance engaged
    Eigen::VectorXd x_op, u_op;
};

// The operating point named by controller.operating_point (default "upright").
Eigen::VectorXd operating_point_from_json(const nlohmann::json& controller, const core::Plant& plant);

// ideal_sensors: the rig measures every state exactly (only the "ideal" estimator then).
// Ranges checked: catch_deg in [0, 180], estimator.cutoff_rad_s > 0, Qn_diag >= 0,
// Rn_diag > 0, references' t_start_s >= 0 and period_s > 0 (docs/cli.md). u_limit_v: the
// actuator's limit, which the delay compensation's held command is clamped to.
ControllerPlan controller_from_json(const nlohmann::json& controller, const core::Plant& plant, double dt_s,
                                    bool ideal_sensors, const Limits& limits = {},
                                    double u_limit_v = std::numeric_limits<double>::infinity());

}  // namespace fulcrum::requests
