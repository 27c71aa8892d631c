#include "core/runtime/runner.hpp"

#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <chrono>
#include <memory>
#include <vector>

namespace fulcrum::core {

std::string RunOutcome::status() const {
    switch (reason) {
        case StopReason::completed: return "completed";
        case StopReason::user_stop: return "stopped";
        // A run whose rig lost too many samples did not measure what it claims: not completed.
        case StopReason::held_limit:
        case StopReason::rig_error:
        case StopReason::exception:
        case StopReason::overrun_limit:
        case StopReason::recording_full: return "failed";
    }
    return "failed";
}

namespace {

// SCHED_FIFO for the loop thread while it runs, above the network and writer threads, so
// clients and SQLite on the same two cores do not make it late. Without the privilege (not
// root, no CAP_SYS_NICE) it runs at normal priority and the timing says so.
class FifoScope {
public:
    explicit FifoScope(bool want) {
        if (!want) return;
        sched_param sp{};
        sp.sched_priority = 50;
        on_ = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
    }
    ~FifoScope() {
        if (!on_) return;
        sched_param sp{};
        pthread_setschedparam(pthread_self(), SCHED_OTHER, &sp);
    }
    FifoScope(const FifoScope&) = delete;
    FifoScope& operator=(const FifoScope&) = delete;
    bool on() const { return on_; }

private:
    bool on_ = false;
};

}  // namespace

RunOutcome run_experiment(Rig& rig, Controller& controller, Recording& recording, double duration_s, double dt_s,
                          const RunOptions& options, const std::atomic<bool>* stop) {
    const std::int64_t N = sample_count(duration_s, dt_s);
    std::unique_ptr<Clock> clock;
    if (rig.paces_itself()) clock = std::make_unique<RigPacedClock>();
    else if (options.realtime) clock = std::make_unique<WallClock>(options.spin_s);
    else clock = std::make_unique<SimulatedClock>();

    RunOutcome out;
    out.timing.realtime = clock->is_real_time();
    out.timing.clock = clock->name();
    std::vector<double> lateness;
    if (clock->is_real_time()) {
        lateness.reserve(static_cast<std::size_t>(N));
        // Touch the pages now, not in the loop.
        lateness.assign(static_cast<std::size_t>(N), 0.0);
        lateness.clear();
    }
    LoopOptions lo;
    lo.duration_s = duration_s;
    lo.dt_s = dt_s;
    lo.overrun_stop = options.overrun_stop;
    lo.stop = stop;
    lo.max_held_samples = options.max_held_samples;
    lo.held_limit_hint = options.held_limit_hint;
    lo.lateness = clock->is_real_time() ? &lateness : nullptr;

    LoopResult r;
    const auto t0 = std::chrono::steady_clock::now();
    {
        FifoScope fifo(clock->is_real_time() && options.fifo);
        out.timing.fifo = fifo.on();
        r = run_loop(rig, controller, *clock, recording, lo);
    }
    out.timing.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    out.reason = r.reason;
    out.error = r.error;
    out.safe_stop = r.safe_stop;
    out.timing.samples = r.samples;
    out.timing.overruns = r.overruns;
    out.timing.max_consecutive_overruns = r.max_consecutive_overruns;
    out.timing.held_samples = r.held_samples;
    if (!lateness.empty()) {
        std::sort(lateness.begin(), lateness.end());
        const auto at = [&](double q) {
            return 1e6 * lateness[static_cast<std::size_t>(q * static_cast<double>(lateness.size() - 1))];
        };
        out.timing.lateness_p50_us = at(0.5);
        out.timing.lateness_p99_us = at(0.99);
        out.timing.lateness_max_us = 1e6 * lateness.back();
    }
    return out;
}

}  // namespace fulcrum::core
