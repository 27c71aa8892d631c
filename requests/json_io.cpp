#include "requests/json_io.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "requests/design.hpp"

namespace fulcrum::requests {

namespace {

// A string value in a message, cut short: the message must not echo a megabyte back.
std::string quoted(const std::string& s) {
    return "\"" + (s.size() <= 40 ? s : s.substr(0, 40) + "...") + "\"";
}

std::string number_text(double v) {
    char buf[40];
    if (v == std::floor(v) && std::abs(v) < 1e15) std::snprintf(buf, sizeof buf, "%.0f", v);
    else std::snprintf(buf, sizeof buf, "%.6g", v);
    return buf;
}

// A finite entry of a matrix, vector or pole list beyond kMaxEntry: refused naming it.
double entry(const nlohmann::json& j, const std::string& field) {
    const double v = number_from_json(j, field);
    if (std::isfinite(v) && std::abs(v) > kMaxEntry)
        throw RequestError(field, field + " must be at most 1e15 in magnitude, got " + number_text(v), "value");
    return v;
}

std::string too_large(const std::string& field, std::size_t count, const char* what, std::size_t max) {
    return field + " has " + std::to_string(count) + " " + what + "; at most " + std::to_string(max) +
           " are accepted (limit max_states)";
}

}  // namespace

std::string join_field(const std::string& parent, const std::string& key) {
    return parent.empty() ? key : parent + "." + key;
}

std::string index_field(const std::string& parent, std::size_t i) { return parent + "[" + std::to_string(i) + "]"; }

std::string json_type(const nlohmann::json& j) {
    if (j.is_null()) return "null";
    if (j.is_number()) return "number";
    return j.type_name();  // "boolean", "string", "array", "object", "binary", "discarded"
}

double number_from_json(const nlohmann::json& j, const std::string& field) {
    if (!j.is_number())
        throw RequestError(field, field + " must be a number, got " + json_type(j) +
                                      (j.is_string() ? " " + quoted(j.get_ref<const std::string&>()) : ""),
                           "value");
    return j.get<double>();
}

Eigen::MatrixXd matrix_from_json(const nlohmann::json& j, const std::string& field, bool allow_scalar,
                                 std::size_t max_dim) {
    if (allow_scalar && j.is_number()) return Eigen::MatrixXd::Constant(1, 1, entry(j, field));
    if (!j.is_array())
        throw RequestError(field, field + " must be a matrix given as a list of rows, e.g. [[1, 0], [0, 1]]" +
                                      std::string(allow_scalar ? " (or a number)" : "") + "; got " + json_type(j),
                           "value");
    if (j.empty()) return Eigen::MatrixXd();
    if (!j[0].is_array())
        throw RequestError(field, field + " must be a list of rows, e.g. [[1, 0], [0, 1]]; its first entry is " +
                                      json_type(j[0]) + ", not a row",
                           "value");
    const std::size_t rows = j.size(), cols = j[0].size();
    if (rows > max_dim) throw RequestError(field, too_large(field, rows, "rows", max_dim), "too_large");
    if (cols > max_dim) throw RequestError(field, too_large(field, cols, "columns", max_dim), "too_large");
    Eigen::MatrixXd M(rows, cols);
    for (std::size_t i = 0; i < rows; ++i) {
        const std::string row = index_field(field, i);
        if (!j[i].is_array())
            throw RequestError(row, row + " must be a row (a list of numbers), got " + json_type(j[i]), "value");
        if (j[i].size() != cols)
            throw RequestError(field, field + " has rows of different lengths: row 0 has " + std::to_string(cols) +
                                          " entries, row " + std::to_string(i) + " has " + std::to_string(j[i].size()),
                               "dimension");
        for (std::size_t k = 0; k < cols; ++k)
            M(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(k)) =
                entry(j[i][k], index_field(row, k));
    }
    return M;
}

Eigen::VectorXd vector_from_json(const nlohmann::json& j, const std::string& field, std::size_t max_len) {
    if (!j.is_array() || j.empty())
        throw RequestError(field, field + " must be a non-empty list of numbers, got " +
                                      (j.is_array() ? std::string("an empty list") : json_type(j)),
                           "value");
    if (j.size() > max_len) throw RequestError(field, too_large(field, j.size(), "entries", max_len), "too_large");
    Eigen::VectorXd v(static_cast<Eigen::Index>(j.size()));
    for (std::size_t i = 0; i < j.size(); ++i)
        v(static_cast<Eigen::Index>(i)) = entry(j[i], index_field(field, i));
    return v;
}

std::vector<std::complex<double>> poles_from_json(const nlohmann::json& j, const std::string& field,
                                                  std::size_t max_len) {
    if (!j.is_array())
        throw RequestError(field, field + " must be a list of poles, each a number or [re, im]; got " + json_type(j),
                           "value");
    if (j.size() > max_len) throw RequestError(field, too_large(field, j.size(), "poles", max_len), "too_large");
    std::vector<std::complex<double>> out;
    out.reserve(j.size());
    for (std::size_t i = 0; i < j.size(); ++i) {
        const std::string item = index_field(field, i);
        if (j[i].is_number()) {
            out.emplace_back(entry(j[i], item), 0.0);
        } else if (j[i].is_array() && j[i].size() == 2) {
            out.emplace_back(entry(j[i][0], index_field(item, 0)), entry(j[i][1], index_field(item, 1)));
        } else {
            const std::string got = j[i].is_array() ? "a list of " + std::to_string(j[i].size()) : json_type(j[i]);
            throw RequestError(field, item + " must be a number or a pair [re, im], got " + got, "value");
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

void require_object(const nlohmann::json& j, const std::string& field, const std::string& hint) {
    if (j.is_object()) return;
    const std::string name = field.empty() ? "the spec" : field;
    throw RequestError(field, name + " must be an object" + hint + ", got " + json_type(j), "value");
}

void reject_unknown_keys(const nlohmann::json& j, const std::vector<std::string>& allowed, const std::string& where) {
    std::string list;
    for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
    require_object(j, where, " (fields: " + list + ")");
    for (const auto& item : j.items()) {
        if (std::find(allowed.begin(), allowed.end(), item.key()) != allowed.end()) continue;
        const std::string field = join_field(where, item.key());
        throw RequestError(field,
                           "unknown field " + quoted(field) + (where.empty() ? "" : " in " + where) + "; allowed: " + list,
                           "value");
    }
}

std::string string_in(const nlohmann::json& j, const std::string& key, const std::string& fallback,
                      const std::string& field) {
    if (!j.is_object()) return fallback;
    const auto it = j.find(key);
    if (it == j.end()) return fallback;
    if (!it->is_string()) throw RequestError(field, field + " must be a string, got " + json_type(*it), "value");
    return it->get<std::string>();
}

bool bool_in(const nlohmann::json& j, const std::string& key, bool fallback, const std::string& field) {
    if (!j.is_object()) return fallback;
    const auto it = j.find(key);
    if (it == j.end()) return fallback;
    if (!it->is_boolean())
        throw RequestError(field, field + " must be true or false, got " + json_type(*it), "value");
    return it->get<bool>();
}

nlohmann::json object_in(const nlohmann::json& j, const std::string& key, const std::string& field,
                         const std::string& hint) {
    if (!j.is_object()) return nlohmann::json::object();
    const auto it = j.find(key);
    if (it == j.end() || it->is_null()) return nlohmann::json::object();
    require_object(*it, field, hint);
    return *it;
}

void check_text(const nlohmann::json& j, const std::string& key, const std::string& field) {
    (void)string_in(j, key, "", field);
}

std::string NumberRange::describe() const {
    std::string lo, hi;
    if (std::isfinite(min)) lo = (min_open ? "> " : ">= ") + number_text(min);
    if (std::isfinite(max)) hi = (max_open ? "< " : "<= ") + number_text(max);
    std::string s = whole ? "a whole number" : "";
    if (!lo.empty() || !hi.empty()) {
        if (!s.empty()) s += " ";
        s += lo + (!lo.empty() && !hi.empty() ? " and " : "") + hi;
    }
    if (s.empty()) s = "finite";
    return s + unit;
}

void check_range(double v, const std::string& field, const NumberRange& r) {
    const bool ok = std::isfinite(v) && (r.min_open ? v > r.min : v >= r.min) && (r.max_open ? v < r.max : v <= r.max) &&
                    (!r.whole || v == std::floor(v));
    if (!ok) throw RequestError(field, field + " must be " + r.describe() + ", got " + number_text(v), "value");
}

double number_in(const nlohmann::json& j, const std::string& key, double fallback, const std::string& field) {
    if (!j.is_object()) return fallback;
    const auto it = j.find(key);
    if (it == j.end() || it->is_null()) return fallback;
    const double v = number_from_json(*it, field);
    if (!std::isfinite(v)) throw RequestError(field, field + " must be finite", "non_finite");
    return v;
}

double number_in(const nlohmann::json& j, const std::string& key, double fallback, const std::string& field,
                 const NumberRange& range) {
    if (!j.is_object()) return fallback;
    const auto it = j.find(key);
    if (it == j.end() || it->is_null()) return fallback;
    const double v = number_in(j, key, fallback, field);
    check_range(v, field, range);
    return v;
}

}  // namespace fulcrum::requests
