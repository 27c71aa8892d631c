#pragma once
// One experiment from start to end, the same for the CLI (`fulcrum simulate`) and the server:
// picks the clock (the rig's own pace, the wall clock for a real-time run, simulated time for a
// fast one), raises the calling thread to SCHED_FIFO for a real-time run (when permitted) and
// back afterwards, runs the loop into the recording, and sums up its timing.
//
// Timing of a real-time run: lateness = wake-up - deadline per sample [us], reported as p50,
// p99 and max; overruns = samples whose work ended after the next deadline.
#include <atomic>
#include <cstdint>
#include <string>

#include "core/runtime/control_loop.hpp"

namespace fulcrum::core {

struct RunOptions {
    bool realtime = false;  // wall clock; false: simulated time, as fast as it computes
    double spin_s = 0.0;    // real-time: spin the last part of each wait (clock.hpp)
    bool fifo = true;       // real-time: ask for SCHED_FIFO priority 50
    int overrun_stop = 0;   // stop after this many consecutive overruns; 0: never
    // Stop (StopReason::held_limit, status "failed") when more rows than this are held (not
    // measured); -1: no limit. The hint is the error's account of the limit (LoopOptions).
    std::int64_t max_held_samples = -1;
    std::string held_limit_hint;
};

struct RunTiming {
    bool realtime = false;
    std::string clock;  // "simulated", "wall", "wall+spin", "rig"
    bool fifo = false;  // the loop thread got SCHED_FIFO
    std::int64_t samples = 0, overruns = 0, max_consecutive_overruns = 0;
    std::int64_t held_samples = 0;  // rows the rig did not measure (marked held)
    double lateness_p50_us = 0, lateness_p99_us = 0, lateness_max_us = 0;
    double wall_s = 0;  // the loop's wall time
};

struct RunOutcome {
    StopReason reason = StopReason::completed;
    std::string error;
    RigStatus safe_stop = RigStatus::ok;
    RunTiming timing;
    // "completed", "stopped" (a user's stop) or "failed" (anything else: a rig error, overruns,
    // too many held rows, ...).
    std::string status() const;
};

// Runs on the calling thread until the run ends or *stop becomes true. Throws RigError when
// the rig cannot be configured or activated, core::Error for a bad duration / dt.
RunOutcome run_experiment(Rig& rig, Controller& controller, Recording& recording, double duration_s, double dt_s,
                          const RunOptions& options, const std::atomic<bool>* stop = nullptr);

}  // namespace fulcrum::core
