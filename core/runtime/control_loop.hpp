#pragma once
// The sampled control loop, the same for every rig and every clock. For k = 0 .. N-1,
// t_k = k dt, N = floor(duration / dt) + 1:
//   clock.wait_until(t_k)           sleep to the absolute deadline (or not: see clock.hpp)
//   rig.read(t_k, dt)               measure y_k (or not: rig.held(), a sample lost on the line)
//   u_k = controller.update(...)    compute
//   rig.write(t_k, dt, u_k)         apply; the rig reports what it really applied
//   recording.append(row_k)         t, x (if known), u applied, x_hat, y, mode, held
// It never allocates, locks, logs or touches a socket; a stop request is one relaxed atomic
// load per sample. An overrun is a sample whose work ended after the next deadline.
//
// Safe stop: the loop holds the rig through a RigSession, whose destructor sends a zero command
// and deactivates the rig on every way out: the run's end, a user's stop, a rig error, an
// exception from the controller, too many overruns, too many held rows, a full recording. The
// loop itself never throws; its result says why it ended.
#include <Eigen/Dense>
#include <atomic>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/runtime/clock.hpp"
#include "core/runtime/controller.hpp"
#include "core/runtime/recording.hpp"
#include "core/runtime/rig.hpp"

namespace fulcrum::core {

// A rig that could not be configured or activated (before any sample).
class RigError : public std::runtime_error {
public:
    RigError(RigStatus status, const std::string& message) : std::runtime_error(message), status_(status) {}
    RigStatus status() const { return status_; }

private:
    RigStatus status_;
};

// Owns a rig's active period: configure() + activate() on construction (RigError when either
// fails), and on destruction (or safe_stop()) a zero command, then deactivate().
class RigSession {
public:
    explicit RigSession(Rig& rig);
    ~RigSession();
    RigSession(const RigSession&) = delete;
    RigSession& operator=(const RigSession&) = delete;

    // Idempotent; returns the first non-ok status of the zero write / deactivate.
    RigStatus safe_stop(double t, double period) noexcept;
    Rig& rig() { return rig_; }

private:
    Rig& rig_;
    bool stopped_ = false;
    double t_ = 0.0, period_ = 0.0;
};

// held_limit: more rows held (not measured, Rig::held()) than LoopOptions::max_held_samples.
enum class StopReason { completed, user_stop, rig_error, exception, overrun_limit, recording_full, held_limit };
const char* to_string(StopReason reason);

struct LoopOptions {
    double duration_s = 0.0, dt_s = 0.0;
    // Stop (reason overrun_limit) after this many consecutive overruns; 0: never.
    int overrun_stop = 0;
    const std::atomic<bool>* stop = nullptr;  // set by another thread: stop after this sample
    // Per-sample lateness of the clock's wake-up [s], capacity reserved by the caller
    // (reserve N): the loop writes lateness[k] for k < lateness->capacity() only.
    std::vector<double>* lateness = nullptr;
    // Stop (reason held_limit) as soon as more than this many rows were held (Rig::held(): the
    // rig had no new sample for them); -1: no limit. The row that passes the limit is recorded.
    std::int64_t max_held_samples = -1;
    // Said after "N of the M rows so far were held (not measured): more than " in the error:
    // what the limit is and what to do, in the caller's words (empty: "max_held_samples = L").
    std::string held_limit_hint;
};

struct LoopResult {
    std::int64_t samples = 0;
    StopReason reason = StopReason::completed;
    std::string error;  // what went wrong (rig, exception, overruns)
    std::int64_t overruns = 0, max_consecutive_overruns = 0;
    std::int64_t held_samples = 0;        // rows the rig did not measure (Rig::held() after the read)
    RigStatus safe_stop = RigStatus::ok;  // how the final zero command and deactivate went
};

// Samples in a run of duration_s at dt_s: floor(duration_s / dt_s) + 1.
std::int64_t sample_count(double duration_s, double dt_s);

// Runs the loop on `rig` (configured and activated here; RigError when that fails, the only
// exception it lets out). The recording's layout must match the rig and the controller.
LoopResult run_loop(Rig& rig, Controller& controller, Clock& clock, Recording& recording, const LoopOptions& options);

}  // namespace fulcrum::core
