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

void RunManager::start(std::int64_t id, requests::PreparedRun run) {
    auto state = std::make_shared<Run>();
    state->id = id;
    state->realtime = run.options.realtime;
    state->recording = std::make_unique<core::Recording>(run.layout, run.samples());
    Run& ref = *state;
    {
        // The thread is assigned under the lock: the writer joins a run's thread as soon as
        // it has delivered its end, which for a short fast run can come before start()
        // would otherwise have stored the std::thread.
        std::lock_guard<std::mutex> lock(mutex_);
        runs_[id] = state;
        ref.thread = std::thread([this, &ref, r = std::move(run)]() mutable { loop(std::move(r), ref); });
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

void RunManager::stop_all() {
    std::unique_lock<std::mutex> lock(mutex_);
    for (auto& [id, r] : runs_) r->stop = true;
    cv_.wait(lock, [this] { return runs_.empty(); });
}

bool RunManager::drain(Run& r) {
    if (!r.started_sent) {
        sink_.on_started(r.id);
        r.started_sent = true;
    }
    // Read `done` before the row count: once the loop has ended, every row it wrote is visible.
    const bool ended = r.done.load(std::memory_order_acquire);
    const core::Recording& rec = *r.recording;
    const std::int64_t piece = static_cast<std::int64_t>(r.realtime ? batch_rows_ : 500 * batch_rows_);
    const std::int64_t batch = static_cast<std::int64_t>(batch_rows_);
    const std::int64_t published = rec.rows();
    while (r.delivered < published) {
        const std::int64_t waiting = published - r.delivered;
        // A real-time run goes out in whole frames while it runs; the tail goes at the end.
        if (!ended && waiting < batch) break;
        std::int64_t n = std::min(waiting, piece);
        if (!ended && n > batch) n -= n % batch;
        sink_.on_samples(r.id, r.delivered, rec.row(r.delivered), n, rec.width());
        r.delivered += n;
    }
    if (!ended) return false;
    sink_.on_finished(r.id, r.status, r.result, r.error);
    return true;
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
        for (const auto& r : active) {
            bool over = false;
            try {
                over = drain(*r);
            } catch (const std::exception& e) {
                // A failing sink must not take the writer, and every run's data, down with it.
                // What this batch held is lost to the sink (the store, the clients); say so once.
                log::error("runs", std::string("the sink failed; rows from ") + std::to_string(r->delivered) +
                                       " of this run may be missing from the store: " + e.what(),
                           {0, r->id});
                over = r->done.load(std::memory_order_acquire);
                if (!over) r->delivered = r->recording->rows();  // skip what failed, go on with the rest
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

void RunManager::loop(requests::PreparedRun run, Run& state) {
    std::string status = "failed", error;
    nlohmann::json result;
    core::RunOutcome outcome;
    try {
        outcome = core::run_experiment(*run.rig, *run.controller, *state.recording, run.duration_s, run.dt_s,
                                       run.options, &state.stop);
        status = outcome.status();
        error = outcome.error;
        if (outcome.safe_stop != core::RigStatus::ok)
            error += (error.empty() ? "" : "; ") + std::string("the safe stop reported ") + core::to_string(outcome.safe_stop);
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
    result["timing"] = requests::timing_json(outcome.timing);
    state.status = status;
    state.error = error;
    state.result = std::move(result);
    state.done.store(true, std::memory_order_release);  // publishes the three fields above
}

}  // namespace fulcrum::server
