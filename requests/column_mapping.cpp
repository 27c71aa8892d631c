#include "requests/column_mapping.hpp"

#include <algorithm>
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
    return units.is_object() && units.contains(column) && units[column].is_string() ? units[column].get<std::string>() : si;
}

// The mapped column; an exported run's "theta_rad" answers to "theta" read in rad.
const std::vector<double>& column_of(const CsvTable& table, const std::string& column, const std::string& field,
                                     const std::string& name, const std::string& unit) {
    const int c = table.find(column, unit);
    if (c < 0)
        throw RequestError(field, name + " has no column \"" + column + "\"; its columns: " + table.names_list(), "value");
    return table.columns[static_cast<std::size_t>(c)];
}

}  // namespace

double unit_factor(const json& units, const std::string& column, const std::string& si) {
    if (!units.is_object() || !units.contains(column)) return 1.0;
    const std::string field = "units." + column;
    if (!units[column].is_string()) throw RequestError(field, field + " must be a unit name, got " + json_type(units[column]), "value");
    const std::string unit = units[column].get<std::string>();
    for (const UnitTable& t : kUnits) {
        if (si != t.si) continue;
        const auto it = t.factors.find(unit);
        if (it != t.factors.end()) return it->second;
        std::vector<std::string> names;
        for (const auto& f : t.factors) names.push_back(f.first);
        throw RequestError(field, "column \"" + column + "\" is read as " + si + ": its unit must be one of " + join(names) +
                                      ", got \"" + unit + "\"", "value");
    }
    if (unit == si) return 1.0;
    throw RequestError(field, "column \"" + column + "\" is read as " + si + " and cannot be converted from \"" + unit + "\"", "value");
}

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
                throw RequestError(field, "\"" + state + "\" is not a state of " + plant.id() + "; its states: " + join(names), "value");
            if (!col.is_string()) throw RequestError(field, field + " must be a column name, got " + json_type(col), "value");
            m.outputs.push_back({static_cast<Eigen::Index>(it - names.begin()), col.get<std::string>()});
        }
    }
    m.units = object_in(request, "units", "units");
    return m;
}

MappedRun map_columns(const core::Plant& plant, const CsvTable& table, const std::string& name, const ColumnMapping& m,
                      bool need_input) {
    const auto names = plant.state_names();
    const auto state_units = plant.state_units();
    MappedRun r;
    const Eigen::Index N = static_cast<Eigen::Index>(table.rows());
    const auto& t = column_of(table, m.t, "columns.t", name, read_unit(m.units, m.t, "s"));
    const double ft = unit_factor(m.units, m.t, "s");
    r.t.resize(N);
    for (Eigen::Index k = 0; k < N; ++k) r.t(k) = t[static_cast<std::size_t>(k)] * ft;
    for (Eigen::Index k = 1; k < N; ++k)
        if (!(r.t(k) > r.t(k - 1)))
            throw RequestError("columns.t", name + ": time column \"" + m.t + "\" is not increasing at data row " +
                                                std::to_string(k + 1) + " (line " + std::to_string(k + 2) + ": " +
                                                core::format_number(t[static_cast<std::size_t>(k)]) + " after " +
                                                core::format_number(t[static_cast<std::size_t>(k - 1)]) + ")",
                               "value");
    if (need_input || table.find(m.input, read_unit(m.units, m.input, "V")) >= 0) {
        const auto& u = column_of(table, m.input, "columns.input", name, read_unit(m.units, m.input, "V"));
        r.u = Eigen::Map<const Eigen::VectorXd>(u.data(), N) * unit_factor(m.units, m.input, "V");
    }
    if (!m.excitation.empty()) {
        const auto& x = column_of(table, m.excitation, "columns.excitation", name, read_unit(m.units, m.excitation, "V"));
        r.excitation = Eigen::Map<const Eigen::VectorXd>(x.data(), N) * unit_factor(m.units, m.excitation, "V");
    }
    r.y.resize(N, static_cast<Eigen::Index>(m.outputs.size()));
    for (std::size_t j = 0; j < m.outputs.size(); ++j) {
        const Eigen::Index s = m.outputs[j].first;
        const std::string& sname = names[static_cast<std::size_t>(s)];
        std::string column = m.outputs[j].second;
        const std::string& si = state_units[static_cast<std::size_t>(s)];
        if (column.empty()) column = table.find(sname + "_meas", read_unit(m.units, sname + "_meas", si)) >= 0 ? sname + "_meas" : sname;
        const auto& y = column_of(table, column, "columns.outputs." + sname, name, read_unit(m.units, column, si));
        r.y.col(static_cast<Eigen::Index>(j)) =
            Eigen::Map<const Eigen::VectorXd>(y.data(), N) * unit_factor(m.units, column, state_units[static_cast<std::size_t>(s)]);
        r.outputs.push_back(s);
    }
    return r;
}

}  // namespace fulcrum::requests
