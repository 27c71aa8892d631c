#include "requests/column_mapping.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <map>

#include "core/constants.hpp"
#include "core/control/checks.hpp"
#include "requests/design.hpp"
#include "requests/json_io.hpp"

namespace fulcrum::requests {

namespace {

using nlohmann::json;

// Units a column may be given in, by the SI unit of what it is read as: factor to SI.
struct UnitTable {
    const char* si;
    std::map<std::string, double> factors;
};
const UnitTable kUnits[] = {
    {"rad", {{"rad", 1.0}, {"deg", kDegree}, {"rev", 2.0 * kPi}}},
    {"rad/s", {{"rad/s", 1.0}, {"deg/s", kDegree}, {"rpm", 2.0 * kPi / 60.0}}},
    {"m", {{"m", 1.0}, {"cm", 0.01}, {"mm", 0.001}}},
    {"m/s", {{"m/s", 1.0}, {"cm/s", 0.01}, {"mm/s", 0.001}}},
    {"s", {{"s", 1.0}, {"ms", 1e-3}, {"us", 1e-6}}},
    {"V", {{"V", 1.0}, {"mV", 1e-3}}},
};

std::string join(const std::vector<std::string>& v) {
    std::string out;
    for (const auto& s : v) out += (out.empty() ? "" : ", ") + s;
    return out;
}

// The unit a column is read in: the mapping's for it, else the SI unit of what it holds.
std::string read_unit(const json& units, const std::string& column, const std::string& si) {
    return units.is_object() && units.contains(column) && units[column].is_string() ? units[column].get<std::string>()
                                                                                    : si;
}

std::string format_cell(double v) {
    char b[32];
    const auto r = std::to_chars(b, b + sizeof b, v);
    return std::string(b, r.ptr);
}

}  // namespace

double unit_factor(const json& units, const std::string& column, const std::string& si) {
    if (!units.is_object() || !units.contains(column)) return 1.0;
    const std::string field = "units." + column;
    if (!units[column].is_string())
        throw RequestError(field, field + " must be a unit name, got " + json_type(units[column]), "value");
    const std::string unit = units[column].get<std::string>();
    for (const UnitTable& t : kUnits) {
        if (si != t.si) continue;
        const auto it = t.factors.find(unit);
        if (it != t.factors.end()) return it->second;
        std::vector<std::string> names;
        for (const auto& f : t.factors) names.push_back(f.first);
        throw RequestError(field,
                           "column \"" + column + "\" is read as " + si + ": its unit must be one of " + join(names) +
                               ", got \"" + unit + "\"",
                           "value");
    }
    if (unit == si) return 1.0;
    throw RequestError(field,
                       "column \"" + column + "\" is read as " + si + " and cannot be converted from \"" + unit + "\"",
                       "value");
}

namespace {

// The mapped column, resolved against the header; an exported run's "theta_rad" answers to
// "theta" read in rad. index -1 when it is missing and optional.
ResolvedColumn resolve(const json& units, const std::vector<std::string>& names, const std::string& column,
                       const std::string& si, const std::string& field, const std::string& name, bool required) {
    ResolvedColumn c;
    c.column = column;
    c.si = si;
    c.unit = read_unit(units, column, si);
    c.field = field;
    c.index = find_column(names, column, c.unit);
    if (c.index < 0 && required)
        throw RequestError(field, name + " has no column \"" + column + "\"; its columns: " + names_list(names),
                           "value");
    c.factor = unit_factor(units, column, si);
    return c;
}

}  // namespace

ColumnMapping column_mapping_from_json(const json& request, const core::Plant& plant, bool allow_excitation) {
    const auto names = plant.state_names();
    const json columns = object_in(request, "columns", "columns");
    std::vector<std::string> keys = {"t", "outputs", "input"};
    if (allow_excitation) keys.push_back("excitation");
    reject_unknown_keys(columns, keys, "columns");
    ColumnMapping m;
    m.t = string_in(columns, "t", "t", "columns.t");
    m.input = string_in(columns, "input", "u", "columns.input");
    if (allow_excitation) m.excitation = string_in(columns, "excitation", "", "columns.excitation");
    const json outputs = object_in(columns, "outputs", "columns.outputs");
    if (outputs.empty()) {
        for (Eigen::Index s : plant.measured_states()) m.outputs.push_back({s, ""});
    } else {
        for (const auto& [state, col] : outputs.items()) {
            const std::string field = "columns.outputs." + state;
            const auto it = std::find(names.begin(), names.end(), state);
            if (it == names.end())
                throw RequestError(field,
                                   "\"" + state + "\" is not a state of " + plant.id() + "; its states: " + join(names),
                                   "value");
            if (!col.is_string())
                throw RequestError(field, field + " must be a column name, got " + json_type(col), "value");
            m.outputs.push_back({static_cast<Eigen::Index>(it - names.begin()), col.get<std::string>()});
        }
    }
    m.units = object_in(request, "units", "units");
    return m;
}

ResolvedColumns resolve_columns(const core::Plant& plant, const std::vector<std::string>& names,
                                const std::string& name, const ColumnMapping& m, bool need_input) {
    const auto state_names = plant.state_names();
    const auto state_units = plant.state_units();
    ResolvedColumns r;
    r.t = resolve(m.units, names, m.t, "s", "columns.t", name, true);
    r.input = resolve(m.units, names, m.input, "V", "columns.input", name, need_input);
    if (!m.excitation.empty())
        r.excitation = resolve(m.units, names, m.excitation, "V", "columns.excitation", name, true);
    r.held.column = "held";
    r.held.field = "csv";
    r.held.index = find_column(names, "held");
    for (const auto& [s, mapped] : m.outputs) {
        const std::string& sname = state_names[static_cast<std::size_t>(s)];
        const std::string& si = state_units[static_cast<std::size_t>(s)];
        std::string column = mapped;
        if (column.empty())
            column = find_column(names, sname + "_meas", read_unit(m.units, sname + "_meas", si)) >= 0 ? sname + "_meas"
                                                                                                       : sname;
        r.outputs.push_back(resolve(m.units, names, column, si, "columns.outputs." + sname, name, true));
        r.states.push_back(s);
    }
    return r;
}

double to_si(const ResolvedColumn& c, double value, std::int64_t row, std::size_t line, std::string_view text) {
    const double v = value * c.factor;
    if (std::isfinite(v) || !std::isfinite(value)) return v;
    throw RequestError(c.field,
                       "column " + quote_cell(c.column) + " row " + std::to_string(row) +
                           (line ? " (line " + std::to_string(line) + ")" : std::string()) + ": " +
                           (text.empty() ? format_cell(value) : std::string(text.substr(0, kCsvQuoteChars))) + " " +
                           c.unit + " is not finite in " + c.si,
                       "non_finite");
}

bool held_value(double value, std::string_view text, const std::string& where) {
    if (value == 0.0 || value == 1.0) return value == 1.0;
    const std::string shown = text.empty() ? format_cell(value) : std::string(text);
    throw RequestError("csv",
                       where + ", column \"held\": " + quote_cell(shown) +
                           " is not 0 or 1; the held column marks each row 1 (held: the rig did not measure it) or "
                           "0 (measured)",
                       "value");
}

RequestError time_not_increasing(const std::string& name, const std::string& column, std::int64_t row, std::size_t line,
                                 std::string_view now, std::string_view before) {
    return RequestError("columns.t",
                        name + ": time column \"" + column + "\" is not increasing at data row " + std::to_string(row) +
                            " (line " + std::to_string(line) + ": " + std::string(now.substr(0, kCsvQuoteChars)) +
                            " after " + std::string(before.substr(0, kCsvQuoteChars)) + ")",
                        "value");
}

MappedRun map_columns(const core::Plant& plant, const CsvTable& table, const std::string& name, const ColumnMapping& m,
                      bool need_input) {
    const ResolvedColumns cols = resolve_columns(plant, table.names, name, m, need_input);
    const Eigen::Index N = static_cast<Eigen::Index>(table.rows());
    // Column c of the table in SI, every value finite after the scaling (the table's are before).
    const auto scaled = [&](const ResolvedColumn& c) {
        const auto& raw = table.columns[static_cast<std::size_t>(c.index)];
        Eigen::VectorXd out(N);
        for (Eigen::Index k = 0; k < N; ++k) out(k) = to_si(c, raw[static_cast<std::size_t>(k)], k + 1, 0, {});
        return out;
    };
    MappedRun r;
    r.t = scaled(cols.t);
    const auto& t = table.columns[static_cast<std::size_t>(cols.t.index)];
    for (Eigen::Index k = 1; k < N; ++k)
        if (!(r.t(k) > r.t(k - 1)))
            throw time_not_increasing(name, m.t, k + 1, static_cast<std::size_t>(k + 2),
                                      core::format_number(t[static_cast<std::size_t>(k)]),
                                      core::format_number(t[static_cast<std::size_t>(k - 1)]));
    if (cols.input.index >= 0) r.u = scaled(cols.input);
    if (cols.excitation.index >= 0) r.excitation = scaled(cols.excitation);
    r.y.resize(N, static_cast<Eigen::Index>(cols.outputs.size()));
    for (std::size_t j = 0; j < cols.outputs.size(); ++j)
        r.y.col(static_cast<Eigen::Index>(j)) = scaled(cols.outputs[j]);
    r.outputs = cols.states;
    if (cols.held.index >= 0) {
        const auto& h = table.columns[static_cast<std::size_t>(cols.held.index)];
        r.held.resize(static_cast<std::size_t>(N));
        for (Eigen::Index k = 0; k < N; ++k)
            r.held[static_cast<std::size_t>(k)] =
                held_value(h[static_cast<std::size_t>(k)], {}, name + ": data row " + std::to_string(k + 1));
    }
    return r;
}

}  // namespace fulcrum::requests
