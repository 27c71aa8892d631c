#include "server/run_manager.hpp"

#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <chrono>
#include <cmath>

#include "core/errors.hpp"

namespace fulcrum::server {

nlohmann::json RunTiming::to_json() const {
    return {{"realtime", realtime},           {"samples", samples},           {"sched_fifo", fifo},
            {"overruns", overruns},           {"lateness_p50_us", lateness_p50_us},
            {"lateness_p99_us", lateness_p99_us}, {"lateness_max_us", lateness_max_us}};
}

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

void RunManager::start(std::int64_t id, spec::PreparedRun run, bool realtime) {
    auto state = std::make_shared<Run>();
    state->id = id;
    state->realtime = realtime;
    const auto rows = static_cast<std::size_t>(std::floor(run.duration_s / run.dt_s + 1e-9)) + 1;
    state->ring = std::make_unique<SampleRing>(std::min<std::size_t>(rows, 16384), run.columns.size());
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
    // Read `done` before the ring: once the loop has ended, every row it wrote is visible.
    const bool ended = r.done.load(std::memory_order_acquire);
    SampleRing& ring = *r.ring;
    const std::size_t piece = r.realtime ? batch_rows_ : 50 * batch_rows_;
    std::vector<double> rows;
    for (;;) {
        const auto waiting = static_cast<std::size_t>(ring.written() - ring.consumed());
        // A real-time run goes out in whole frames while it runs; the tail goes at the end.
        if (waiting == 0 || (!ended && waiting < batch_rows_)) break;
        const std::int64_t first = ring.consumed();
        rows.clear();
        ring.pop(rows, piece);
        sink_.on_samples(r.id, first, rows, ring.cols());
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
            } catch (...) {
                // A failing sink must not take the writer, and every run's data, down with it.
                over = r->done.load(std::memory_order_acquire);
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

void RunManager::loop(spec::PreparedRun run, Run& state) {
    using clock = std::chrono::steady_clock;
    const bool realtime = state.realtime;
    core::SimulatedRig& rig = *run.rig;
    const Eigen::Index n = run.plant->n(), m = run.plant->m();
    const auto p = static_cast<Eigen::Index>(rig.measured_names().size());
    const std::size_t cols = run.columns.size();
    SampleRing& ring = *state.ring;
    // Everything the run records is allocated and touched before the first sample: a vector
    // that grows copies megabytes in the middle of a sample, and a first write to a fresh page
    // is a page fault, which a real-time loop cannot afford either.
    const auto N = static_cast<std::size_t>(std::floor(run.duration_s / run.dt_s + 1e-9)) + 1;
    std::vector<double> t(N), xs(N * static_cast<std::size_t>(n)), us(N * static_cast<std::size_t>(m));
    std::vector<int> modes(N);
    std::vector<double> lateness_us(realtime ? N : 0);
    std::vector<double> row(cols);
    std::size_t k = 0, late = 0;
    RunTiming timing;
    timing.realtime = realtime;
    std::string status = "completed", error;

    core::LoopHooks hooks;
    hooks.true_state = [&]() -> const Eigen::VectorXd& { return rig.state(); };
    hooks.on_sample = [&](const core::SampleView& v) {
        if (k >= N) return false;  // cannot happen with run_loop_streaming's count; never write past
        t[k] = v.t;
        for (Eigen::Index i = 0; i < n; ++i) xs[k * n + i] = (*v.x)(i);
        for (Eigen::Index i = 0; i < m; ++i) us[k * m + i] = v.u(i);
        modes[k] = v.mode;
        ++k;
        std::size_t c = 0;
        row[c++] = v.t;
        for (Eigen::Index i = 0; i < n; ++i) row[c++] = (*v.x)(i);
        for (Eigen::Index i = 0; i < m; ++i) row[c++] = v.u(i);
        for (Eigen::Index i = 0; i < n; ++i) row[c++] = v.x_hat(i);
        for (Eigen::Index i = 0; i < p; ++i) row[c++] = v.y(i);
        row[c++] = v.mode;
        // A full ring means the writer is 16 s behind (real time) or outrun (fast): wait for it
        // rather than lose the row.
        while (!ring.push_row(row.data())) std::this_thread::sleep_for(std::chrono::microseconds(200));
        return !state.stop.load(std::memory_order_relaxed);
    };
    const auto t0 = clock::now();
    if (realtime) {
        // A real-time run asks for SCHED_FIFO above the network and writer threads, so
        // WebSocket clients and SQLite on the same cores do not make it late. Without the
        // privilege (not root, no CAP_SYS_NICE) it runs at normal priority and says so.
        sched_param sp{};
        sp.sched_priority = 50;
        timing.fifo = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
        hooks.pace = [&](double t_next) {
            const auto deadline = t0 + std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(t_next));
            if (clock::now() > deadline) ++timing.overruns;  // the work ran past the next deadline
            std::this_thread::sleep_until(deadline);
            if (late < lateness_us.size())
                lateness_us[late++] = std::chrono::duration<double, std::micro>(clock::now() - deadline).count();
        };
    }
    try {
        run_loop_streaming(rig, *run.controller, run.duration_s, run.dt_s, m, hooks);
        if (state.stop) {
            status = "stopped";
            // Safe stop: the input goes to zero (a simulated rig just records it).
            rig.write(Eigen::VectorXd::Zero(m));
        }
    } catch (const std::exception& e) {
        status = "failed";
        error = e.what();
    }
    if (realtime) {
        // Back to normal priority for the scoring below, which is not real-time work.
        sched_param sp{};
        pthread_setschedparam(pthread_self(), SCHED_OTHER, &sp);
    }

    timing.samples = static_cast<std::int64_t>(k);
    if (late > 0) {
        std::sort(lateness_us.begin(), lateness_us.begin() + static_cast<std::ptrdiff_t>(late));
        auto pct = [&](double q) { return lateness_us[static_cast<std::size_t>(q * static_cast<double>(late - 1))]; };
        timing.lateness_p50_us = pct(0.5);
        timing.lateness_p99_us = pct(0.99);
        timing.lateness_max_us = lateness_us[late - 1];
    }
    nlohmann::json result;
    if (k > 0) {
        core::RunRecord rec;  // what summarize() scores
        rec.t.assign(t.begin(), t.begin() + static_cast<std::ptrdiff_t>(k));
        using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
        rec.x = Eigen::Map<RowMajor>(xs.data(), static_cast<Eigen::Index>(k), n);
        rec.u = Eigen::Map<RowMajor>(us.data(), static_cast<Eigen::Index>(k), m);
        rec.mode.assign(modes.begin(), modes.begin() + static_cast<std::ptrdiff_t>(k));
        try {
            result = spec::summarize(run, rec);
        } catch (const std::exception& e) {
            if (status == "completed") status = "failed";
            if (error.empty()) error = e.what();
        }
    }
    result["timing"] = timing.to_json();
    state.status = status;
    state.error = error;
    state.result = std::move(result);
    state.done.store(true, std::memory_order_release);  // publishes the three fields above
}

}  // namespace fulcrum::server
