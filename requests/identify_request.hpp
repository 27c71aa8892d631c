#pragma once
// An identification request, as `fulcrum identify SPEC.json` and POST /api/identify take it
// (docs/cli.md, "identify"):
//   {"plant": "qube", "parameter_set": "default", "params": {...},
//    "data": [{"csv": "run.csv", "name": "..."}],             estimation experiments
//    "validation": [{"csv": "other.csv"}],                    compared with the estimate only
//    "columns": {"t": "t", "outputs": {"arm": "arm_meas", ...}, "input": "u", "excitation": "e"},
//    "units": {"<column>": "deg" | "rad" | "rev" | "s" | "ms" | "us" | "m" | "cm" | "mm" | "V" | "mV"},
//    "loop": "open" | "closed", "controller": {"K": [[...]], "u_limit_v": 10},
//    "x0": "estimate" | "first_sample" | [...],               the estimation runs' start
//    (options.validation_x0: "estimate" | "first_sample", the validation runs')
//    "estimate": {"b_r": {"initial": 0.003, "min": 1e-5, "max": 0.1, "tied": ["k_t"]}, ...},
//    "options": {"segment_s": 0, "max_step_s": 0.001, "max_iterations": 100,
//                "output_weights": {"arm": 1, "pendulum": 1}}}
// "estimate": {} (nothing to estimate) is the model validation of the given parameters.
// Every error is a RequestError naming the field (a CSV's errors name the file, the line and
// the column); a set the data cannot identify is RequestError("estimate", ..., "not_identifiable").
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/identify/experiment.hpp"
#include "core/identify/grey_box.hpp"
#include "core/plants/plant.hpp"
#include "requests/column_mapping.hpp"
#include "requests/csv_reader.hpp"

namespace fulcrum::requests {

// A data entry's samples and where they came from.
struct DataTable {
    CsvTable table;
    std::string name;          // for messages and the report
    bool stored = false;       // a stored run: the store's names (t, <state>_meas, u), SI units
    std::int64_t run_id = -1;  // a stored run's id
    nlohmann::json K;          // a stored run's gain (null: none), the closed loop's default
};
// Where a data entry's samples come from: {"csv": path} here; the server adds {"run_id": N}.
// RequestError naming `field` for what it cannot read.
using DataSource = std::function<DataTable(const nlohmann::json& entry, const std::string& field)>;
// {"csv": "path"} read from the file system, a relative path as it stands (from the working
// directory).
DataTable csv_file_source(const nlohmann::json& entry, const std::string& field);
// The same with a relative path taken from `dir` (the CLI: the spec file's directory, so a
// spec and its data move together).
DataSource csv_files_in(const std::string& dir);

struct PreparedIdentification {
    std::unique_ptr<core::Plant> plant;
    std::vector<core::Experiment> data, validation;
    core::LoopModel loop;
    std::vector<core::ParameterGuess> estimate;
    core::GreyBoxOptions options;
    bool estimate_x0 = false;            // the estimation runs' starts: fitted
    bool estimate_validation_x0 = true;  // the validation runs' starts: fitted with the estimated model
    std::vector<std::int64_t> estimation_runs, validation_runs;  // the stored runs read
};

// Everything checked before anything is fitted. `max_substeps_per_sample` bounds the RK4
// substeps one sample interval of any data entry may need (a gap of t in the data, at
// options.max_step_s): past it a RequestError naming the entry ("data[0]"), kind too_large.
PreparedIdentification prepare_identification(
    const nlohmann::json& request, const DataSource& source = csv_file_source,
    std::int64_t max_substeps_per_sample = core::kDefaultMaxSubstepsPerSample);

// The fit (or, with nothing to estimate, the validation) and its report (docs/cli.md).
// on_iteration as GreyBoxOptions::on_iteration (null: none). A cancel flag set in
// prepared.options.simulation.cancel stops the work within a model substep: the report then
// says "cancelled": true with the estimate so far and no fits.
nlohmann::json identify(PreparedIdentification& prepared,
                        const std::function<bool(const core::GreyBoxIteration&)>& on_iteration = nullptr);

}  // namespace fulcrum::requests
