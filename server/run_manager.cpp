#include "server/run_manager.hpp"

#include <algorithm>
#include <chrono>

#include "core/log/logger.hpp"
#include "core/runtime/control_loop.hpp"
#include "core/runtime/runner.hpp"

namespace fulcrum::server {

RunManager::RunManager(RunSink& sink, std::size_t batch_rows)
    : sink_(sink), batch_rows_(std::max<std::size_t>(1, batch_rows)), writer_([this] { writer(); }) {}

RunManager::~RunManager() {
    stop_all();
    {
        std::lock_guard<std::mutex> lock(mutex_);
        quit_ = true;
    }
    cv_.notify_all();
    writer_.join();
}

std::size_t RunManager::recording_bytes(const requests::PreparedRun& run) {
    return static_cast<std::size_t>(run.samples()) * run.layout.width() * sizeof(double);
}

RunManager::Load RunManager::load() const {
    std::lock_guard<std::mutex> lock(mutex_);
    Load l;
    for (const auto& [id, r] : runs_) {
        ++l.runs;
        if (r->realtime) ++l.realtime_runs;
        l.recording_bytes += r->bytes;
    }
    return l;
}

void RunManager::start(std::int64_t id, requests::PreparedRun run) {
    auto state = std::make_shared<Run>();
    state->id = id;
    state->realtime = run.options.realtime;
    state->bytes = recording_bytes(run);
    state->recording = std::make_unique<core::Recording>(run.layout, run.samples());  // may throw: nothing started
    state->prepared = std::move(run);
    Run& ref = *state;
    {
        // The thread is assigned under the lock: the writer joins a run's thread as soon as
        // it has delivered its end, which for a short fast run can come before start()
        // would otherwise have stored the std::thread.
        std::lock_guard<std::mutex> lock(mutex_);
        ref.thread = std::thread([this, &ref] { loop(ref); });  // may throw: nothing started
        runs_[id] = state;
    }
    cv_.notify_all();
}

bool RunManager::stop(std::int64_t id) {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = runs_.find(id);
    if (it == runs_.end() || it->second->done.load(std::memory_order_acquire)) return false;
    it->second->stop = true;
    return true;
}

bool RunManager::running(std::int64_t id) const {
    std::lock_guard<std::mutex> lock(mutex_);
    return runs_.count(id) != 0;
}

std::size_t RunManager::active() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return runs_.size();
}

void RunManager::stop_all(double timeout_s) {
    std::unique_lock<std::mutex> lock(mutex_);
    for (auto& [id, r] : runs_) r->stop = true;
    if (cv_.wait_for(lock, std::chrono::duration<double>(timeout_s), [this] { return runs_.empty(); })) return;
    // The sink cannot take what is left (a full or held disk): the loops have stopped (input
    // at zero); their ends go to on_end_lost in the writer's next pass.
    log::error("runs", std::to_string(runs_.size()) + " runs' data did not reach the store within " +
                           std::to_string(timeout_s).substr(0, 4) + " s of the stop; giving up on it");
    giving_up_ = true;
    const bool gone = cv_.wait_for(lock, std::chrono::seconds(1), [this] { return runs_.empty(); });
    giving_up_ = false;
    if (!gone)
        log::error("runs",
                   std::to_string(runs_.size()) + " runs' loops have not ended 2 s after the stop; left running");
}

bool RunManager::give_up(const Run& r, std::chrono::steady_clock::time_point now) const {
    if (!r.done.load(std::memory_order_acquire)) return false;  // its loop runs: wait for its safe stop
    if (r.end_failed && now - r.end_failed_since >= std::chrono::duration<double>(kEndRetryS)) return true;
    return giving_up_ && (r.end_failed || r.busy || r.sink_failed);
}

void RunManager::abandon(Run& r) {
    std::string why = r.last_failure;
    if (r.delivered < r.recording->rows())
        why += "; rows " + std::to_string(r.delivered) + " to " + std::to_string(r.recording->rows() - 1) +
               " were not stored";
    try {
        sink_.on_end_lost(r.id, r.status, r.result, r.error, why);
    } catch (const std::exception& e) {
        log::error("runs", "the run's end was given up (" + why + ") and the sink failed to take note: " + e.what(),
                   {0, r.id});
    }
}

bool RunManager::drain(Run& r) {
    if (!r.started_sent) {
        // Offered again only when the sink was busy: a permanent failure here ends the run
        // like one of on_samples (sink_failed), and its end is still delivered.
        r.started_sent = true;
        try {
            sink_.on_started(r.id);
        } catch (const SinkBusy&) {
            r.started_sent = false;
            throw;
        }
    }
    // Read `done` before the row count: once the loop has ended, every row it wrote is visible.
    const bool ended = r.done.load(std::memory_order_acquire);
    const core::Recording& rec = *r.recording;
    const std::int64_t piece = static_cast<std::int64_t>(r.realtime ? batch_rows_ : 500 * batch_rows_);
    const std::int64_t batch = static_cast<std::int64_t>(batch_rows_);
    const std::int64_t published = rec.rows();
    while (!r.sink_failed && r.delivered < published) {
        const std::int64_t waiting = published - r.delivered;
        // A real-time run goes out in whole frames while it runs; the tail goes at the end.
        if (!ended && waiting < batch) break;
        std::int64_t n = std::min(waiting, piece);
        if (!ended && n > batch) n -= n % batch;
        // `delivered` moves only once the sink has taken the rows: a call that throws is
        // offered the same rows again.
        sink_.on_samples(r.id, r.delivered, rec.row(r.delivered), n, rec.width());
        r.delivered += n;
    }
    if (!ended) return false;
    if (!r.final_ready) {
        r.final_ready = true;
        if (r.sink_failed) {
            // The run is what the store holds: its first `delivered` rows, scored as such.
            const std::string why = "storing the samples failed at row " + std::to_string(r.delivered) + " (" +
                                    r.sink_error + "); the run was stopped with the input at zero and its " +
                                    std::to_string(r.delivered) + " stored samples kept";
            r.error = r.error.empty() ? why : why + "; " + r.error;
            r.status = "failed";
            const nlohmann::json timing = r.result.value("timing", nlohmann::json());
            r.result = nlohmann::json::object();
            if (r.delivered > 0) {
                try {
                    const std::size_t w = rec.width();
                    const std::vector<double> rows(rec.data(), rec.data() + static_cast<std::size_t>(r.delivered) * w);
                    r.result = requests::summarize(r.prepared, *core::Recording::from_rows(rec.layout(), rows));
                } catch (const std::exception& e) {
                    log::warn("runs", std::string("the stored samples could not be scored: ") + e.what(), {0, r.id});
                }
            }
            r.result["timing"] = timing;
        }
    }
    sink_.on_finished(r.id, r.status, r.result, r.error);
    return true;
}

void RunManager::sink_failed(Run& r, const std::exception* e, bool busy) {
    const auto now = std::chrono::steady_clock::now();
    const std::string what = e ? e->what() : "a non-exception was thrown";
    r.last_failure = what;
    if (busy) {
        // Nothing is lost: the rows stay in the recording and are offered again.
        if (!r.busy)
            log::warn("runs",
                      "the store is busy (" + what + "); rows from " + std::to_string(r.delivered) +
                          " wait in memory and are offered again",
                      {0, r.id});
        if (!r.busy) r.busy_since = now;
        r.busy = true;
        r.next_try = now + std::chrono::milliseconds(100);
        return;
    }
    r.next_try = now + std::chrono::seconds(1);
    if (!r.done.load(std::memory_order_acquire) || !r.final_ready) {
        if (!r.sink_failed) {
            r.sink_failed = true;
            r.sink_error = what;
            r.stop = true;  // the safe stop zeroes the input; the loop ends within a sample
            log::error("runs",
                       "storing the run failed at row " + std::to_string(r.delivered) + ": " + what +
                           "; the run is stopped (input to zero), its stored samples are kept and scored",
                       {0, r.id});
            r.next_try = now;  // deliver the end as soon as the loop has stopped
        }
        return;
    }
    // on_finished itself failed: the run is over, its end waits here and is offered again,
    // for kEndRetryS (then give_up).
    if (!r.end_failed) {
        log::error("runs",
                   "the run's end could not be stored (" + what + "); retrying every second for " +
                       std::to_string(static_cast<int>(kEndRetryS)) + " s",
                   {0, r.id});
        r.end_failed_since = now;
    }
    r.end_failed = true;
}

void RunManager::writer() {
    std::unique_lock<std::mutex> lock(mutex_);
    for (;;) {
        if (runs_.empty()) {
            if (quit_) return;
            cv_.wait(lock, [this] { return quit_ || !runs_.empty(); });
            continue;
        }
        std::vector<std::shared_ptr<Run>> active;
        for (const auto& [id, r] : runs_) active.push_back(r);
        lock.unlock();
        // The sink may be slow (disk, clients): no lock is held while it works.
        std::vector<std::int64_t> delivered;
        const auto now = std::chrono::steady_clock::now();
        for (const auto& r : active) {
            if (now < r->next_try && !(giving_up_ && give_up(*r, now))) continue;
            bool over = false;
            try {
                over = drain(*r);
                if (r->busy) {
                    log::info("runs",
                              "the store took rows again after " +
                                  std::to_string(std::chrono::duration_cast<std::chrono::milliseconds>(
                                                     std::chrono::steady_clock::now() - r->busy_since)
                                                     .count()) +
                                  " ms; nothing was lost",
                              {0, r->id});
                    r->busy = false;
                }
            } catch (const SinkBusy& e) {
                sink_failed(*r, &e, true);
            } catch (const std::exception& e) {
                sink_failed(*r, &e, false);
            } catch (...) {
                sink_failed(*r, nullptr, false);
            }
            if (!over && give_up(*r, std::chrono::steady_clock::now())) {
                abandon(*r);
                over = true;
            }
            if (over) {
                r->thread.join();  // the loop has returned: this is immediate
                delivered.push_back(r->id);
            }
        }
        lock.lock();
        for (const std::int64_t id : delivered) runs_.erase(id);
        if (!delivered.empty()) cv_.notify_all();
        // Poll: the loops never signal (a notify is a system call in their real-time path).
        if (!runs_.empty()) cv_.wait_for(lock, std::chrono::milliseconds(2));
    }
}

void RunManager::loop(Run& state) {
    requests::PreparedRun& run = state.prepared;
    std::string status = "failed", error;
    nlohmann::json result;
    core::RunOutcome outcome;
    try {
        outcome = core::run_experiment(*run.rig, *run.controller, *state.recording, run.duration_s, run.dt_s,
                                       run.options, &state.stop);
        status = outcome.status();
        error = outcome.error;
        if (outcome.safe_stop != core::RigStatus::ok) {
            error += (error.empty() ? "" : "; ") + std::string("the safe stop reported ") +
                     core::to_string(outcome.safe_stop);
            // A physical rig that did not confirm its stop is not known to be safe: a fault.
            if (run.hardware) {
                status = "failed";
                error += ": " + run.rig->last_error();
            }
        }
    } catch (const std::exception& e) {
        // The rig could not be configured or activated: no sample was taken.
        error = e.what();
    }
    if (state.recording->rows() > 0) {
        try {
            result = requests::summarize(run, *state.recording);
        } catch (const std::exception& e) {
            if (status == "completed") status = "failed";
            if (error.empty()) error = e.what();
        }
    }
    result["timing"] = requests::run_timing_json(run, outcome.timing);
    state.status = status;
    state.error = error;
    state.result = std::move(result);
    state.done.store(true, std::memory_order_release);  // publishes the three fields above
}

}  // namespace fulcrum::server
