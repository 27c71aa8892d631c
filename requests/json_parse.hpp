#pragma once
// The one way a request's text becomes JSON (a CLI spec file, an API request body), with the
// limits that keep a hostile document from costing more than its bytes:
//   - nested deeper than max_depth arrays / objects: refused while parsing, at the first
//     bracket past the limit (a 100,000-deep "[[[[..." costs 65 brackets, no recursion), so
//     nothing downstream (dump, copy, compare, destroy, our own walks) ever sees one;
//   - not valid JSON (syntax, bad UTF-8, NaN / Infinity, which JSON does not have), or a
//     number too large for a double (1e999: "not finite").
// Errors are RequestError(field "body", ..., kind "too_deep" | "json").
#include <cstddef>
#include <nlohmann/json.hpp>
#include <string_view>

namespace fulcrum::requests {

// Levels of nesting a request may have: [1] is 1 level, {"a": [1]} 2. The deepest request
// Fulcrum reads has 4 (a pole [re, im] in controller.estimator.poles).
inline constexpr std::size_t kMaxJsonDepth = 64;

// RequestError("body", "request body is nested deeper than 64 levels ...", "too_deep"), or
// RequestError("body", "request body is not valid JSON: ...", "json").
nlohmann::json parse_request_json(std::string_view text, std::size_t max_depth = kMaxJsonDepth);

}  // namespace fulcrum::requests
