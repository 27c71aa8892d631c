#include "core/runtime/control_loop.hpp"

#include <cmath>

#include "core/control/checks.hpp"

namespace fulcrum::core {

const char* to_string(StopReason reason) {
    switch (reason) {
        case StopReason::completed: return "completed";
        case StopReason::user_stop: return "user_stop";
        case StopReason::rig_error: return "rig_error";
        case StopReason::exception: return "exception";
        case StopReason::overrun_limit: return "overrun_limit";
        case StopReason::recording_full: return "recording_full";
        case StopReason::held_limit: return "held_limit";
    }
    return "unknown";
}

RigSession::RigSession(Rig& rig) : rig_(rig) {
    RigStatus s = rig_.configure();
    if (s != RigStatus::ok) {
        stopped_ = true;  // nothing was activated: nothing to stop
        throw RigError(s, "the rig could not be configured (" + std::string(to_string(s)) + "): " + rig_.last_error());
    }
    s = rig_.activate();
    if (s != RigStatus::ok) {
        // It may have half-started (an amplifier on): take it down before reporting. The safe
        // stop's own write and deactivate set last_error() too ("write before activate()"): the
        // cause is what activate() said, taken first.
        const std::string why = rig_.last_error();
        safe_stop(0.0, 0.0);
        throw RigError(s, "the rig could not be activated (" + std::string(to_string(s)) + "): " + why);
    }
}

RigSession::~RigSession() { safe_stop(t_, period_); }

RigStatus RigSession::safe_stop(double t, double period) noexcept {
    if (stopped_) return RigStatus::ok;
    stopped_ = true;
    RigStatus first = RigStatus::ok;
    try {
        const Eigen::VectorXd zero = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(rig_.command_channels().size()));
        first = rig_.write(t, period, zero);
        const RigStatus d = rig_.deactivate();
        if (first == RigStatus::ok) first = d;
    } catch (...) {
        // A driver must not throw here (rig.hpp); if one does, the stop is reported as failed
        // rather than lost, and the destructor stays noexcept.
        first = RigStatus::error;
    }
    return first;
}

std::int64_t sample_count(double duration_s, double dt_s) {
    require_positive("dt_s", dt_s);
    require_positive("duration_s", duration_s);
    return static_cast<std::int64_t>(std::floor(duration_s / dt_s + 1e-9)) + 1;
}

LoopResult run_loop(Rig& rig, Controller& controller, Clock& clock, Recording& recording, const LoopOptions& o) {
    const std::int64_t N = sample_count(o.duration_s, o.dt_s);
    const double dt = o.dt_s;
    const SampleLayout& layout = recording.layout();
    LoopResult result;
    RigSession session(rig);
    Eigen::VectorXd u_prev = Eigen::VectorXd::Zero(layout.m());
    std::int64_t consecutive = 0;
    double t = 0.0;
    auto fail = [&](StopReason why, std::string what) {
        result.reason = why;
        result.error = std::move(what);
    };
    clock.start();
    try {
        for (std::int64_t k = 0; k < N; ++k) {
            t = static_cast<double>(k) * dt;
            const double late = clock.wait_until(t);
            if (o.lateness && static_cast<std::size_t>(k) < o.lateness->capacity()) o.lateness->push_back(late);
            RigStatus s = rig.read(t, dt);
            if (s != RigStatus::ok) {
                fail(StopReason::rig_error,
                     "read at t = " + std::to_string(t) + " s: " + to_string(s) + ": " + rig.last_error());
                break;
            }
            const bool held = rig.held();
            if (held) ++result.held_samples;
            clock.sample_arrived(t, rig.sample_age_s());
            const Eigen::VectorXd& y = rig.measurements();
            if (k == 0) controller.reset(y);
            const Eigen::VectorXd& u = controller.update(t, y, u_prev);
            s = rig.write(t, dt, u);
            if (s != RigStatus::ok) {
                fail(StopReason::rig_error,
                     "write at t = " + std::to_string(t) + " s: " + to_string(s) + ": " + rig.last_error());
                break;
            }
            u_prev = rig.applied();
            double* row = recording.next_slot();
            if (!row) {
                fail(StopReason::recording_full, "the recording is full at " + std::to_string(k) + " samples");
                break;
            }
            layout.pack(t, rig.true_state(), u_prev, controller.estimate(), y, controller.mode(), held, row);
            recording.publish();
            ++result.samples;
            if (o.max_held_samples >= 0 && result.held_samples > o.max_held_samples) {
                fail(StopReason::held_limit,
                     std::to_string(result.held_samples) + " of the " + std::to_string(result.samples) +
                         " rows so far were held (not measured): more than " +
                         (o.held_limit_hint.empty() ? "max_held_samples = " + std::to_string(o.max_held_samples)
                                                    : o.held_limit_hint));
                break;
            }
            if (o.stop && o.stop->load(std::memory_order_relaxed)) {
                result.reason = StopReason::user_stop;
                break;
            }
            if (clock.is_real_time() && k + 1 < N) {
                if (clock.elapsed() > static_cast<double>(k + 1) * dt) {
                    ++result.overruns;
                    ++consecutive;
                    if (consecutive > result.max_consecutive_overruns) result.max_consecutive_overruns = consecutive;
                    if (o.overrun_stop > 0 && consecutive >= o.overrun_stop) {
                        fail(StopReason::overrun_limit,
                             std::to_string(consecutive) +
                                 " consecutive samples overran their deadline (overrun_stop = " +
                                 std::to_string(o.overrun_stop) + ")");
                        break;
                    }
                } else {
                    consecutive = 0;
                }
            }
        }
    } catch (const std::exception& e) {
        fail(StopReason::exception, std::string("at t = ") + std::to_string(t) + " s: " + e.what());
    }
    result.safe_stop = session.safe_stop(t, dt);
    return result;
}

}  // namespace fulcrum::core
