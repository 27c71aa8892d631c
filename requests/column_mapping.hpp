#pragma once
// A recorded run's CSV read into the plant's terms: which column is the time, which the input,
// which measures which state, and in what unit (docs/cli.md, "identify"; POST /api/runs/import):
//   "columns": {"t": "time_ms", "outputs": {"arm": "arm_deg", "pendulum": "pend_rad"}, "input": "volts"},
//   "units": {"time_ms": "ms", "arm_deg": "deg"}
// Units a column may be given in, by what it is read as: angles rad, deg, rev; rates rad/s,
// deg/s, rpm; lengths m, cm, mm (and per second); time s, ms, us; voltage V, mV.
// Errors are RequestErrors naming the field ("columns.outputs.arm", "units.arm_deg",
// "columns.t") and the file ("run.csv has no column \"arm\"; its columns: t, theta, u").
#include <Eigen/Dense>
#include <nlohmann/json.hpp>
#include <string>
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

// The table's data in SI units. Time strictly increasing (else "columns.t" with the data row
// and the file's line); the input read when need_input or present; y one column per output.
struct MappedRun {
    Eigen::VectorXd t, u, excitation;
    std::vector<Eigen::Index> outputs;  // state index of each column of y
    Eigen::MatrixXd y;
};
MappedRun map_columns(const core::Plant& plant, const CsvTable& table, const std::string& name, const ColumnMapping& mapping,
                      bool need_input);

// The factor from the unit `units` gives `column` in to `si` (1 when none is given).
double unit_factor(const nlohmann::json& units, const std::string& column, const std::string& si);

}  // namespace fulcrum::requests
