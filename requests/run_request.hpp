#pragma once
// A run request: one experiment on a rig (today the simulated one), as `fulcrum simulate`
// and POST /api/runs take it. See docs/cli.md for every field.
//   {"plant": "<id>", "params": {...}, "model": "nonlinear" | "linear",
//    "duration_s": 20, "dt_s": 0.001, "x0": [...],
//    "controller": {...} (controller_request.hpp), "actuator": {...}, "sensors": {...},
//    "disturbances": [...], "seed": 1 (rig_request.hpp),
//    "metrics": {"signal", "band", "window_s", "limits_deg"},
//    "realtime": false, "overrun_stop": 0, "name": "...", "description": "..."}
// Everything is validated before anything runs; every error is a RequestError naming the field.
#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <ostream>
#include <string>

#include "core/plants/plant.hpp"
#include "core/runtime/controller.hpp"
#include "core/runtime/recording.hpp"
#include "core/runtime/rig.hpp"
#include "core/runtime/runner.hpp"
#include "core/runtime/sample_layout.hpp"
#include "requests/metrics_json.hpp"

namespace fulcrum::requests {

// A validated run, ready to go: its plant, rig and controller, the layout of its samples, and
// how to score it.
struct PreparedRun {
    std::unique_ptr<core::Plant> plant;
    std::unique_ptr<core::Rig> rig;
    std::unique_ptr<core::Controller> controller;
    core::SampleLayout layout;
    double duration_s = 0, dt_s = 0;
    core::RunOptions options;          // realtime, overrun_stop
    Eigen::MatrixXd K;
    nlohmann::json design;             // poles etc. when the gain was designed
    RunMetricsOptions metrics;
    std::string signal;                // the balanced signal
    bool has_catch = false;
    std::vector<core::SuccessCheck> checks;  // the plant's, evaluated on the metrics

    std::int64_t samples() const;      // floor(duration_s / dt_s) + 1
};
PreparedRun prepare_run(const nlohmann::json& request);

// The result block of a (possibly partial) run: metrics with the plant's check verdicts,
// samples, K, final state, largest input, when balance engaged.
// Throws RequestError("", ..., "value") for a run without samples.
nlohmann::json summarize(const PreparedRun& run, const core::Recording& recording);
// {"realtime", "clock", "samples", "sched_fifo", "overruns", "max_consecutive_overruns",
//  "lateness_p50_us", "lateness_p99_us", "lateness_max_us", "wall_s"}
nlohmann::json timing_json(const core::RunTiming& timing);

struct Simulation {
    PreparedRun run;
    std::unique_ptr<core::Recording> recording;
    core::RunOutcome outcome;
    nlohmann::json result;            // what `fulcrum simulate` prints
};

// Prepares and runs the request to its end on the calling thread (simulated time unless it
// asks for "realtime"). RequestError(kind "diverged") when the state stopped being finite,
// (kind "run") when the run failed otherwise.
Simulation simulate(const nlohmann::json& request);

// The column meta of a layout, as the API and the WebSocket frames carry it:
//   [{"name": "t", "unit": "s", "role": "time"}, {"name": "x_c", "unit": "m", "role": "state"}, ...]
nlohmann::json layout_json(const core::SampleLayout& layout);

// The run's CSV (core/runtime/csv_writer.hpp, the one format).
void write_csv(const Simulation& sim, std::ostream& out);

}  // namespace fulcrum::requests
