#pragma once
// The design and discretization requests of `fulcrum design` / `fulcrum c2d` (and, later,
// POST /api/design), as JSON in, JSON out. See docs/cli.md for the fields.
//
// design request:
//   {"model": {"A": [[...]], "B": [[...]], "C": [[...]], "D": [[...]], "Ts": 0},
//    "method": "lqr" | "dlqr" | "lqrd" | "place",
//    "Q": [[...]] | "Q_diag": [...], "R": [[...]] | number, "N": [[...]],
//    "Ts": 0.001 (lqrd), "poles": [-7, [-1.7025, 1.1532], ...]}
// design response: K (m x n, u = -K x), closed_loop_poles and open_loop_poles as [re, im]
//   pairs, controllable, ctrb_rank, method, and S / riccati_residual (LQR methods),
//   discrete_model (lqrd), requested_poles / max_pole_error_rel (place).
#include <nlohmann/json.hpp>
#include <string>

#include "core/control/errors.hpp"
#include "core/control/state_space.hpp"

namespace fulcrum::requests {

// A bad request: the field path in the request ("model.B", "Q_diag", "poles[1]") and what
// kind of problem it is ("dimension", "not_stabilizable", ...), for the CLI's and the API's
// {"error", "field", "kind"} answers.
class RequestError : public core::Error {
public:
    RequestError(std::string field, const std::string& message, std::string kind)
        : core::Error(std::move(field), message), kind_(std::move(kind)) {}
    const std::string& kind() const noexcept { return kind_; }

private:
    std::string kind_;
};

// "dimension", "non_finite", "value", "weight", "not_controllable", "not_stabilizable",
// "not_detectable", "riccati", "poles" for the core's error types.
std::string error_kind(const core::Error& e);

// {"A", "B", "C", "D", "Ts"} -> StateSpace; errors name "<field>.A" etc.
core::StateSpace model_from_json(const nlohmann::json& j, const std::string& field = "model");
nlohmann::json model_to_json(const core::StateSpace& model);

// Throw RequestError for every bad input; never print.
nlohmann::json design(const nlohmann::json& request);
nlohmann::json c2d(const nlohmann::json& request);

}  // namespace fulcrum::requests
