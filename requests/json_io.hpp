#pragma once
// JSON <-> Eigen conversions for request specs, and checked access to a spec's fields, with
// errors that name the request field by its full path ("model.A", "Q_diag[1]", "poles[2]",
// "controller.estimator.type"). Nothing here lets a nlohmann::json exception out: a value of
// the wrong type is a RequestError (requests/design.hpp) naming where it is, of kind "value"
// ("dimension", "non_finite", "too_large" where that is the problem).
#include <Eigen/Dense>
#include <complex>
#include <cstddef>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace fulcrum::requests {

inline constexpr std::size_t kNoLimit = std::numeric_limits<std::size_t>::max();
// The largest magnitude of an entry of a matrix, vector or pole list (model, weights, gains,
// poles, x0, noise): beyond any lab model (seed 003 weighs the QUBE with R = 5e12), and far
// enough below the double range that the numerics' products cannot overflow. Infinite entries pass, for the core's own checks.
inline constexpr double kMaxEntry = 1e15;

// Field paths: join_field("controller", "R") == "controller.R", join_field("", "x0") == "x0";
// index_field("poles", 2) == "poles[2]".
std::string join_field(const std::string& parent, const std::string& key);
std::string index_field(const std::string& parent, std::size_t i);
// "null", "boolean", "number", "string", "array", "object", for messages.
std::string json_type(const nlohmann::json& j);

// Entries are numbers of magnitude <= kMaxEntry (or not finite: the caller's checks name them).
// [[a, b], [c, d]] -> 2x2. A bare number is taken as 1x1 when allow_scalar is set.
// [] (empty list) is an empty matrix. Rows must have equal length. More than max_dim rows or
// columns: RequestError(field, ..., "too_large") before anything is read.
Eigen::MatrixXd matrix_from_json(const nlohmann::json& j, const std::string& field, bool allow_scalar = false,
                                 std::size_t max_dim = kNoLimit);
// [a, b, c] -> vector of 3 (non-empty; at most max_len entries).
Eigen::VectorXd vector_from_json(const nlohmann::json& j, const std::string& field, std::size_t max_len = kNoLimit);
// A finite or infinite JSON number (non-numbers are an error naming the field).
double number_from_json(const nlohmann::json& j, const std::string& field);
// [-7, [-1.7, 1.15], [-1.7, -1.15]] -> complex poles (at most max_len).
std::vector<std::complex<double>> poles_from_json(const nlohmann::json& j, const std::string& field,
                                                  std::size_t max_len = kNoLimit);

nlohmann::json to_json(const Eigen::Ref<const Eigen::MatrixXd>& M);
// Poles as [[re, im], ...], imaginary parts below 1e-12 |s| printed as 0.
nlohmann::json poles_to_json(const Eigen::Ref<const Eigen::VectorXcd>& p);

// Throws RequestError naming `where` when j is not an object, or the first key of `j` that is
// not in `allowed` ("unknown field \"Qdiag\" in the spec; allowed: ...") so a typo never
// passes silently.
void reject_unknown_keys(const nlohmann::json& j, const std::vector<std::string>& allowed,
                         const std::string& where);

// j must be an object: RequestError(field, "<field> must be an object<hint>, got <type>").
void require_object(const nlohmann::json& j, const std::string& field, const std::string& hint = "");

// Optional members of an object j (j itself may be anything: a non-object has no members).
// Absent: the fallback. Present with another type (null included): RequestError(field).
std::string string_in(const nlohmann::json& j, const std::string& key, const std::string& fallback,
                      const std::string& field);
bool bool_in(const nlohmann::json& j, const std::string& key, bool fallback, const std::string& field);
// Absent or null: an empty object. An object: it. Anything else: RequestError(field).
nlohmann::json object_in(const nlohmann::json& j, const std::string& key, const std::string& field,
                         const std::string& hint = "");
// A string member that is free text (name, description): absent or a string.
void check_text(const nlohmann::json& j, const std::string& key, const std::string& field);

// The range a numeric field must be in, named in the error ("dt_s must be > 0 and <= 0.1 s").
struct NumberRange {
    double min = -std::numeric_limits<double>::infinity();
    double max = std::numeric_limits<double>::infinity();
    bool min_open = false, max_open = false;  // > min rather than >= min, < max rather than <= max
    bool whole = false;                       // a whole number
    std::string unit;                         // " s", " V" (with its space)
    // "> 0 and <= 0.1 s", "a whole number >= 1 and <= 1000"
    std::string describe() const;
};
// v within r, else RequestError(field, "<field> must be <r>, got <v>", "value").
void check_range(double v, const std::string& field, const NumberRange& r);

// A finite number at j[key], or fallback when absent / null. Non-numbers: RequestError(field,
// "value"), infinite ones "non_finite".
double number_in(const nlohmann::json& j, const std::string& key, double fallback, const std::string& field);
// The same, also within range (the fallback is not checked).
double number_in(const nlohmann::json& j, const std::string& key, double fallback, const std::string& field,
                 const NumberRange& range);

}  // namespace fulcrum::requests
