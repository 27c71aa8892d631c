#pragma once
// A measured run imported from CSV (POST /api/runs/import), stored like any run with
// "source": "imported" (docs/api.md):
//   {"plant": "qube", "name": "sweep 3", "file": "sweep3.csv", "csv": "<the file's text>",
//    "columns": {"t": "time_ms", "outputs": {"arm": "arm_deg", "pendulum": "pend_rad"}, "input": "volts"},
//    "units": {"time_ms": "ms", "arm_deg": "deg"}}
// The rows are laid out as a rig's run (core/runtime/sample_layout.hpp): t, the true states
// NaN (nobody knows them), u (NaN without an input column), the estimates NaN, the plant's
// measured channels from the mapped outputs (NaN for one not given), mode 0, and, when the file
// has a column called "held" (a hardware run's export), the rows' held marks (0 or 1, anything
// else an error naming the row; without it the layout has no held column). So the run lists,
// plots, exports as CSV and feeds `identify` ({"run_id": N}) like a recorded one, and a run's
// own export (GET /api/runs/{id}/samples.csv: t_s, ..., arm_meas_rad, ..., "nan" for the
// unknown) imports again: a mapped cell may be "nan" (unknown, stored NaN), columns not
// mapped may hold any number.
//
// Memory: the CSV is read in one pass, straight from the request's text (parse_import_body
// keeps the "csv" string escaped in the body; no copy of it is made), each row parsed into
// the stored layout's chunks. The row cap and the memory budget are checked while reading:
// ImportLimits::reserve is told before the rows (or the metrics' signals) grow.
//
// Errors: RequestError naming the field; the CSV's name the file, the line and the column
// (field "csv", or the column's for a bad cell, "columns.t" / "columns.outputs.arm" / ... for a
// mapped value that is not finite in SI); an output that is not a measured channel of the
// plant ("columns.outputs.arm_dot"); more than max_rows rows ("csv", too_large, as soon as
// row max_rows + 1 is read).
#include <cstdint>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "core/plants/plant.hpp"
#include "core/runtime/sample_layout.hpp"

namespace fulcrum::requests {

// Rows per chunk of an import: the size of the store's sample chunks the run writer batches.
inline constexpr std::int64_t kImportChunkRows = 10000;

struct ImportLimits {
    std::int64_t max_rows = 0;  // rows a run may keep (max_samples_per_run)
    // Called with the bytes the import is about to take on top of what it holds (a chunk of
    // rows, the metrics' signals); throws to refuse it. Empty: no budget.
    std::function<void(std::size_t bytes)> reserve;
};

struct PreparedImport {
    std::unique_ptr<core::Plant> plant;
    core::SampleLayout layout;
    // Row-major chunks of kImportChunkRows rows (the last one may be shorter),
    // layout.width() values a row.
    std::vector<std::vector<double>> chunks;
    std::int64_t row_count = 0;
    std::string name;
    nlohmann::json spec;     // what the store keeps as the run's spec (without the CSV text)
    nlohmann::json metrics;  // on the measured outputs; null when the balanced signal is not one
};

// A request body with its "csv" text left where it is: `request` is the body without it
// ("csv": ""), `csv` the string's JSON-escaped text in the body (a view: the body must outlive
// it). A body the scan does not take apart (not an object, "csv" not a string, given twice or
// with an escaped key) is parsed whole (`csv_escaped` false; the text is request["csv"]).
// RequestError("body", ...) as requests/json_parse for bad JSON or nesting past max_depth.
struct ImportBody {
    nlohmann::json request;
    std::string_view csv;
    bool csv_escaped = false;
};
ImportBody parse_import_body(const std::string& body, std::size_t max_depth);
ImportBody parse_import_body(std::string&& body, std::size_t max_depth) = delete;  // the view would dangle

PreparedImport prepare_import(const ImportBody& body, const ImportLimits& limits);
// The same for a parsed request, the text in request["csv"].
PreparedImport prepare_import(const nlohmann::json& request, const ImportLimits& limits);

// The plant's sample layout for a run without a simulator: its states, one input "u" [V] a
// channel, its measured states as channels.
core::SampleLayout plant_layout(const core::Plant& plant);

}  // namespace fulcrum::requests
