#include "server/store_janitor.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>

#include "core/log/logger.hpp"
#include "core/runtime/recording.hpp"
#include "requests/run_request.hpp"

namespace fulcrum::server {

StoreJanitor::StoreJanitor(db::RunStore& store, std::function<bool(std::int64_t)> busy, std::int64_t max_recovery_rows,
                           std::function<void()> tick)
    : store_(store), busy_(std::move(busy)), max_recovery_rows_(max_recovery_rows), tick_(std::move(tick)) {
    recover_ = store_.unscored_interrupted();
    for (const std::int64_t id : store_.deleting_runs()) queue_.push_back(id);
    thread_ = std::thread([this] { run(); });
}

StoreJanitor::~StoreJanitor() {
    {
        std::lock_guard<std::mutex> lock(mutex_);
        quit_ = true;
    }
    cv_.notify_all();
    thread_.join();
}

void StoreJanitor::purge(std::int64_t id) {
    {
        std::lock_guard<std::mutex> lock(mutex_);
        queue_.push_back(id);
    }
    cv_.notify_all();
}

bool StoreJanitor::idle(double timeout_s) {
    std::unique_lock<std::mutex> lock(mutex_);
    return cv_.wait_for(lock, std::chrono::duration<double>(timeout_s), [this] { return !working_ && queue_.empty(); });
}

bool StoreJanitor::pause(int ms) {
    std::unique_lock<std::mutex> lock(mutex_);
    return !cv_.wait_for(lock, std::chrono::milliseconds(ms), [this] { return quit_; });
}

void StoreJanitor::recover_all() {
    for (const std::int64_t id : recover_) {
        {
            std::lock_guard<std::mutex> lock(mutex_);
            if (quit_) return;
        }
        try {
            recover(id);
        } catch (const std::exception& e) {
            // The run stays interrupted, without metrics; its samples are kept.
            log::warn("lab", std::string("interrupted run kept without metrics: ") + e.what(), {0, id});
        }
    }
    recover_.clear();
}

void StoreJanitor::run() {
    recover_all();
    std::unique_lock<std::mutex> lock(mutex_);
    working_ = false;
    cv_.notify_all();
    for (;;) {
        if (!cv_.wait_for(lock, std::chrono::seconds(1), [this] { return quit_ || !queue_.empty(); })) {
            lock.unlock();
            maintain();
            lock.lock();
            continue;
        }
        if (quit_) return;
        const std::int64_t id = queue_.front();
        queue_.pop_front();
        working_ = true;
        lock.unlock();
        try {
            purge_now(id);
        } catch (const std::exception& e) {
            // Still marked deleting: hidden, and tried again in kRetryS (or at the next start).
            if (std::find(failed_.begin(), failed_.end(), id) == failed_.end()) {
                log::error("lab",
                           std::string("deleting the run's samples stopped (") + e.what() + "); tried again every " +
                               std::to_string(static_cast<int>(kRetryS)) + " s",
                           {0, id});
                failed_.push_back(id);
            }
            retry_at_ =
                std::chrono::steady_clock::now() +
                std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(kRetryS));
        }
        lock.lock();
        working_ = false;
        cv_.notify_all();
    }
}

void StoreJanitor::maintain() {
    try {
        if (store_.read_only() && store_.try_writable()) {
            // Space came back: the runs the open could not mark are marked now; score them.
            recover_ = store_.unscored_interrupted();
            recover_all();
        }
        if (!store_.read_only()) store_.restore_ballast();
    } catch (const std::exception& e) {
        log::error("lab", std::string("the store's space check failed: ") + e.what());
    }
    if (!failed_.empty() && std::chrono::steady_clock::now() >= retry_at_) {
        std::lock_guard<std::mutex> lock(mutex_);
        for (const std::int64_t id : failed_) queue_.push_back(id);
        failed_.clear();
    }
    if (tick_) tick_();
}

void StoreJanitor::recover(std::int64_t id) {
    const auto row = store_.get(id);
    if (!row) return;
    if (row->sample_count == 0) {
        store_.set_finished_after_start(id, 0.0);
        return;
    }
    if (row->sample_count > max_recovery_rows_)
        throw std::runtime_error("its " + std::to_string(row->sample_count) + " samples are more than the " +
                                 std::to_string(max_recovery_rows_) + " a run may have (max_samples_per_run)");
    // The spec rebuilds the run's layout and scoring (plant, balanced signal, metric options);
    // the samples are those written before the crash, read by the layout.
    const requests::PreparedRun run = requests::prepare_run(row->spec);
    if (!run.layout.matches(row->columns))
        throw std::runtime_error("its stored columns are not the layout its spec gives today");
    std::vector<double> rows;
    rows.reserve(static_cast<std::size_t>(row->sample_count) * row->columns.size());
    store_.for_each_chunk(
        id, [&](std::int64_t, const double* d, std::int64_t n, int cols) { rows.insert(rows.end(), d, d + n * cols); });
    const auto rec = core::Recording::from_rows(run.layout, rows);
    rows = {};
    nlohmann::json result = requests::summarize(run, *rec);
    const double t_last = rec->rows() ? rec->row(rec->rows() - 1)[core::SampleLayout::time_col()] : 0.0;
    // What is known of an interrupted run's timing: what its samples cover, and how many were
    // held (the rows say it). The loop's own figures (overruns, lateness) died with the process.
    const nlohmann::json timing = {{"realtime", run.options.realtime},
                                   {"samples", rec->rows()},
                                   {"held_samples", rec->held_rows()},
                                   {"covered_s", t_last},
                                   {"interrupted", true},
                                   {"overruns", nullptr},
                                   {"lateness_p99_us", nullptr}};
    store_.set_result(id, nullptr, timing, result["metrics"]);
    if (std::isfinite(t_last)) store_.set_finished_after_start(id, t_last);
    log::info("lab", "interrupted run recovered: metrics from its " + std::to_string(rec->rows()) + " stored samples",
              {0, id});
}

void StoreJanitor::reclaim_all() {
    // A vacuum step moves up to `step` pages into the WAL before the file shrinks at the
    // checkpoint: on a full disk, smaller steps, each checkpointed.
    std::int64_t step = kReclaimPages;
    for (;;) {
        std::int64_t free_pages = 0;
        try {
            free_pages = store_.reclaim(step);
        } catch (const db::Error& e) {
            if (!e.full() || step == 1) throw;
            step = std::max<std::int64_t>(1, step / 8);
            store_.checkpoint();
            continue;
        }
        if (free_pages == 0) return;
        if (step < kReclaimPages) store_.checkpoint();
        if (!pause(1)) return;
    }
}

void StoreJanitor::purge_now(std::int64_t id) {
    const auto t0 = std::chrono::steady_clock::now();
    // A run deleted while running is stopped by the caller; its loop ends within a sample and
    // its end is stored (hidden) before its rows go.
    while (busy_(id))
        if (!pause(5)) return;
    const std::uint64_t before = store_.used_bytes();
    std::int64_t chunks = 0, steps = 0;
    for (;;) {
        const std::int64_t n = store_.purge_step(id, kPurgeChunks);
        if (n == 0) break;
        chunks += n;
        ++steps;
        // The store's mutex is free between steps: the writer and the API go first.
        if (!pause(1)) return;
    }
    reclaim_all();
    store_.checkpoint();
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const std::uint64_t after = store_.used_bytes();
    log::info("lab",
              "deleted run purged: " + std::to_string(chunks) + " sample chunks in " + std::to_string(steps) +
                  " steps, " + std::to_string(s).substr(0, 5) + " s; " +
                  std::to_string((before > after ? before - after : 0) >> 20) + " MiB given back to the disk",
              {0, id});
}

}  // namespace fulcrum::server
