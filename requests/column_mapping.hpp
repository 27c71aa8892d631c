#pragma once
// A recorded run's CSV read into the plant's terms: which column is the time, which the input,
// which measures which state, and in what unit (docs/cli.md, "identify"; POST /api/runs/import):
//   "columns": {"t": "time_ms", "outputs": {"arm": "arm_deg", "pendulum": "pend_rad"}, "input": "volts"},
//   "units": {"time_ms": "ms", "arm_deg": "deg"}
// Units a column may be given in, by what it is read as: angles rad, deg, rev; rates rad/s,
// deg/s, rpm; lengths m, cm, mm (and per second); time s, ms, us; voltage V, mV.
// A column called "held" (what a hardware rig's run exports: 1 for a row the rig did not
// measure, 0 for a measured one) is read as the rows' held marks, whatever the mapping; any
// other value in it is an error naming the row and the column.
// Errors are RequestErrors naming the field ("columns.outputs.arm", "units.arm_deg",
// "columns.t") and the file ("run.csv has no column \"arm\"; its columns: t, theta, u").
#include <Eigen/Dense>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "core/plants/plant.hpp"
#include "requests/csv_reader.hpp"

namespace fulcrum::requests {

struct ColumnMapping {
    std::string t = "t", input = "u", excitation;
    // (state index, column); an empty column is the default: "<state>_meas" when the table has
    // it, else "<state>". No entry at all: every measured state of the plant, by default.
    std::vector<std::pair<Eigen::Index, std::string>> outputs;
    nlohmann::json units = nlohmann::json::object();  // {column: unit}
};

// Reads "columns" and "units" of `request` (both optional; keys t, outputs, input, and
// excitation when allow_excitation).
ColumnMapping column_mapping_from_json(const nlohmann::json& request, const core::Plant& plant, bool allow_excitation);

// Where each mapped column of a file is (by its header, `names`) and how it is scaled to SI.
struct ResolvedColumn {
    int index = -1;        // in the header; -1: an optional column the file does not have
    std::string column;    // as mapped ("arm_deg")
    std::string unit, si;  // read in (the mapping's "units", else si) and converted to
    double factor = 1.0;   // unit -> si
    std::string field;     // for errors: "columns.t", "columns.input", "columns.outputs.arm"
};
struct ResolvedColumns {
    ResolvedColumn t, input, excitation;  // input.index -1: none (when not needed); excitation: only when mapped
    ResolvedColumn held;                  // the "held" column; index -1: the file has none (every row measured)
    std::vector<ResolvedColumn> outputs;  // one per output, in the mapping's order
    std::vector<Eigen::Index> states;     // state index of each output
};
// RequestError naming the field when a mapped column is missing (the input only when
// need_input) or a unit does not fit; `name` is the file's.
ResolvedColumns resolve_columns(const core::Plant& plant, const std::vector<std::string>& names,
                                const std::string& name, const ColumnMapping& mapping, bool need_input);

// A cell's value in SI: value * c.factor, or (not finite after the scaling, e.g. 1e308 rev in
// rad) RequestError(c.field, "column 'arm_rev' row 12 (line 13): 1e308 rev is not finite in
// rad", "non_finite"). `text` is the cell as written, `line` its line (0: not known).
double to_si(const ResolvedColumn& c, double value, std::int64_t row, std::size_t line, std::string_view text);

// A held cell: true for 1 (not measured), false for 0 (measured); anything else is
// RequestError("csv", "<where>, column \"held\": 'x' is not 0 or 1 ...", "value"). `where`
// names the file and the row ("run.csv: line 13 (data row 12)").
bool held_value(double value, std::string_view text, const std::string& where);

// The error for time that does not increase: "run.csv: time column "t" is not increasing at
// data row 5 (line 6: 0.002 after 0.003)", field "columns.t".
RequestError time_not_increasing(const std::string& name, const std::string& column, std::int64_t row, std::size_t line,
                                 std::string_view now, std::string_view before);

// The table's data in SI units. Time strictly increasing (else "columns.t" with the data row
// and the file's line); the input read when need_input or present; y one column per output;
// held from a "held" column (empty without one).
struct MappedRun {
    Eigen::VectorXd t, u, excitation;
    std::vector<Eigen::Index> outputs;  // state index of each column of y
    Eigen::MatrixXd y;
    std::vector<bool> held;  // per row: not measured; empty: every row measured
};
MappedRun map_columns(const core::Plant& plant, const CsvTable& table, const std::string& name,
                      const ColumnMapping& mapping, bool need_input);

// The factor from the unit `units` gives `column` in to `si` (1 when none is given).
double unit_factor(const nlohmann::json& units, const std::string& column, const std::string& si);

}  // namespace fulcrum::requests
