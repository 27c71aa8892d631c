#pragma once
// A measured run imported from CSV (POST /api/runs/import), stored like any run with
// "source": "imported" (docs/api.md):
//   {"plant": "qube", "name": "sweep 3", "file": "sweep3.csv", "csv": "<the file's text>",
//    "columns": {"t": "time_ms", "outputs": {"arm": "arm_deg", "pendulum": "pend_rad"}, "input": "volts"},
//    "units": {"time_ms": "ms", "arm_deg": "deg"}}
// The rows are laid out as a rig's run (core/runtime/sample_layout.hpp): t, the true states
// NaN (nobody knows them), u (NaN without an input column), the estimates NaN, the plant's
// measured channels from the mapped outputs (NaN for one not given), mode 0. So the run lists,
// plots, exports as CSV and feeds `identify` ({"run_id": N}) like a recorded one.
// Errors: RequestError naming the field; the CSV's name the file, the line and the column
// (field "csv"); an output that is not a measured channel of the plant
// ("columns.outputs.arm_dot"); more than max_rows rows ("csv", too_large).
#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/plants/plant.hpp"
#include "core/runtime/sample_layout.hpp"

namespace fulcrum::requests {

struct PreparedImport {
    std::unique_ptr<core::Plant> plant;
    core::SampleLayout layout;
    std::vector<double> rows;          // row-major, layout.width() values a row
    std::int64_t row_count = 0;
    std::string name;
    nlohmann::json spec;               // what the store keeps as the run's spec (without the CSV text)
    nlohmann::json metrics;            // on the measured outputs; null when the balanced signal is not one
};

PreparedImport prepare_import(const nlohmann::json& request, std::int64_t max_rows);

// The plant's sample layout for a run without a simulator: its states, one input "u" [V] a
// channel, its measured states as channels.
core::SampleLayout plant_layout(const core::Plant& plant);

}  // namespace fulcrum::requests
