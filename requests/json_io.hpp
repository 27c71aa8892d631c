#pragma once
// JSON <-> Eigen conversions for request specs, with errors that name the request field
// ("model.A", "Q_diag", "poles[2]"). Matrices are lists of rows; poles are numbers or
// [re, im] pairs. Errors are fulcrum::core::Error subclasses, like the core's own.
#include <Eigen/Dense>
#include <complex>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace fulcrum::requests {

// [[a, b], [c, d]] -> 2x2. A bare number is taken as 1x1 when allow_scalar is set.
// [] (empty list) is an empty matrix. Rows must have equal length.
Eigen::MatrixXd matrix_from_json(const nlohmann::json& j, const std::string& field, bool allow_scalar = false);
// [a, b, c] -> vector of 3 (non-empty).
Eigen::VectorXd vector_from_json(const nlohmann::json& j, const std::string& field);
// A finite or infinite JSON number (non-numbers are an error naming the field).
double number_from_json(const nlohmann::json& j, const std::string& field);
// [-7, [-1.7, 1.15], [-1.7, -1.15]] -> complex poles.
std::vector<std::complex<double>> poles_from_json(const nlohmann::json& j, const std::string& field);

nlohmann::json to_json(const Eigen::Ref<const Eigen::MatrixXd>& M);
// Poles as [[re, im], ...], imaginary parts below 1e-12 |s| printed as 0.
nlohmann::json poles_to_json(const Eigen::Ref<const Eigen::VectorXcd>& p);

// Throws ValueError naming the first key of `j` that is not in `allowed` ("unknown field
// \"Qdiag\" in the spec; allowed: ...") so a typo never passes silently.
void reject_unknown_keys(const nlohmann::json& j, const std::vector<std::string>& allowed,
                         const std::string& where);

}  // namespace fulcrum::requests
