#include "requests/json_io.hpp"

#include <algorithm>
#include <cmath>

#include "core/control/errors.hpp"

namespace fulcrum::requests {

using core::DimensionError;
using core::ValueError;

namespace {
std::string type_name(const nlohmann::json& j) { return j.is_null() ? "null" : j.type_name(); }
}  // namespace

double number_from_json(const nlohmann::json& j, const std::string& field) {
    if (!j.is_number())
        throw ValueError(field, field + " must be a number, got " + type_name(j) +
                                    (j.is_string() ? " \"" + j.get<std::string>() + "\"" : ""));
    return j.get<double>();
}

Eigen::MatrixXd matrix_from_json(const nlohmann::json& j, const std::string& field, bool allow_scalar) {
    if (allow_scalar && j.is_number()) return Eigen::MatrixXd::Constant(1, 1, j.get<double>());
    if (!j.is_array())
        throw ValueError(field, field + " must be a matrix given as a list of rows, e.g. [[1, 0], [0, 1]]" +
                                    std::string(allow_scalar ? " (or a number)" : "") + "; got " + type_name(j));
    if (j.empty()) return Eigen::MatrixXd();
    if (!j[0].is_array())
        throw ValueError(field, field + " must be a list of rows, e.g. [[1, 0], [0, 1]]; its first entry is " +
                                    type_name(j[0]) + ", not a row");
    const std::size_t rows = j.size(), cols = j[0].size();
    Eigen::MatrixXd M(rows, cols);
    for (std::size_t i = 0; i < rows; ++i) {
        const std::string row = field + "[" + std::to_string(i) + "]";
        if (!j[i].is_array()) throw ValueError(field, row + " must be a row (a list of numbers), got " + type_name(j[i]));
        if (j[i].size() != cols)
            throw DimensionError(field, field + " has rows of different lengths: row 0 has " + std::to_string(cols) +
                                            " entries, row " + std::to_string(i) + " has " +
                                            std::to_string(j[i].size()));
        for (std::size_t k = 0; k < cols; ++k)
            M(i, k) = number_from_json(j[i][k], row + "[" + std::to_string(k) + "]");
    }
    return M;
}

Eigen::VectorXd vector_from_json(const nlohmann::json& j, const std::string& field) {
    if (!j.is_array() || j.empty())
        throw ValueError(field, field + " must be a non-empty list of numbers, got " +
                                    (j.is_array() ? std::string("an empty list") : type_name(j)));
    Eigen::VectorXd v(j.size());
    for (std::size_t i = 0; i < j.size(); ++i)
        v(i) = number_from_json(j[i], field + "[" + std::to_string(i) + "]");
    return v;
}

std::vector<std::complex<double>> poles_from_json(const nlohmann::json& j, const std::string& field) {
    if (!j.is_array())
        throw ValueError(field, field + " must be a list of poles, each a number or [re, im]; got " + type_name(j));
    std::vector<std::complex<double>> out;
    out.reserve(j.size());
    for (std::size_t i = 0; i < j.size(); ++i) {
        const std::string item = field + "[" + std::to_string(i) + "]";
        if (j[i].is_number()) {
            out.emplace_back(j[i].get<double>(), 0.0);
        } else if (j[i].is_array() && j[i].size() == 2) {
            out.emplace_back(number_from_json(j[i][0], item + "[0]"), number_from_json(j[i][1], item + "[1]"));
        } else {
            throw ValueError(field, item + " must be a number or a pair [re, im], got " + j[i].dump());
        }
    }
    return out;
}

nlohmann::json to_json(const Eigen::Ref<const Eigen::MatrixXd>& M) {
    nlohmann::json rows = nlohmann::json::array();
    for (Eigen::Index i = 0; i < M.rows(); ++i) {
        nlohmann::json row = nlohmann::json::array();
        for (Eigen::Index k = 0; k < M.cols(); ++k) row.push_back(M(i, k));
        rows.push_back(std::move(row));
    }
    return rows;
}

nlohmann::json poles_to_json(const Eigen::Ref<const Eigen::VectorXcd>& p) {
    nlohmann::json out = nlohmann::json::array();
    for (Eigen::Index i = 0; i < p.size(); ++i) {
        const double im = std::abs(p(i).imag()) <= 1e-12 * std::abs(p(i)) ? 0.0 : p(i).imag();
        out.push_back({p(i).real(), im});
    }
    return out;
}

void reject_unknown_keys(const nlohmann::json& j, const std::vector<std::string>& allowed, const std::string& where) {
    for (const auto& item : j.items()) {
        if (std::find(allowed.begin(), allowed.end(), item.key()) != allowed.end()) continue;
        std::string list;
        for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
        const std::string field = where.empty() ? item.key() : where + "." + item.key();
        throw ValueError(field, "unknown field \"" + field + "\"" + (where.empty() ? "" : " in " + where) +
                                    "; allowed: " + list);
    }
}

}  // namespace fulcrum::requests
