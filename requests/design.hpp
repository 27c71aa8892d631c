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
#include <exception>
#include <new>
#include <nlohmann/json.hpp>
#include <string>

#include "core/control/errors.hpp"
#include "core/control/state_space.hpp"
#include "requests/limits.hpp"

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

// Runs f, the reading of a request, and lets only RequestError out: a core::Error becomes one
// with its field and kind; anything else (a nlohmann::json exception, a std::exception) is a
// fault of the request layer, not of the request, and becomes RequestError("", "internal
// error while reading the request: ...", "internal") so no caller ever sees a raw library
// exception (the fuzz target treats kind "internal" as a finding). std::bad_alloc passes.
template <class F>
auto as_request_error(F&& f) -> decltype(f()) {
    try {
        return f();
    } catch (const RequestError&) {
        throw;
    } catch (const core::Error& e) {
        throw RequestError(e.field(), e.what(), error_kind(e));
    } catch (const std::bad_alloc&) {
        throw;
    } catch (const std::exception& e) {
        throw RequestError("", std::string("internal error while reading the request (please report it): ") + e.what(),
                           "internal");
    }
}

// {"A", "B", "C", "D", "Ts"} -> StateSpace; errors name "<field>.A" etc. A model with more
// than limits.max_states states is refused (kind "too_large") before any matrix is read.
core::StateSpace model_from_json(const nlohmann::json& j, const std::string& field = "model",
                                 const Limits& limits = {});
nlohmann::json model_to_json(const core::StateSpace& model);

// Throw RequestError for every bad input, and only RequestError; never print.
nlohmann::json design(const nlohmann::json& request, const Limits& limits = {});
nlohmann::json c2d(const nlohmann::json& request, const Limits& limits = {});

}  // namespace fulcrum::requests
