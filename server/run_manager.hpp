#pragma once
// Runs experiments, each on its own control-loop thread (read, compute, write, then sleep to
// an absolute deadline when real-time), and hands their samples to a sink (the SQLite store,
// the WebSocket fan-out) from one writer thread, so a slow disk or client never delays a loop.
//
// Hand-over: each run has a SampleRing (lock-free SPSC, see sample_ring.hpp) of
// ring_rows = min(run length, 16,384) rows, 16 s at 1 kHz. The loop thread takes no lock,
// allocates nothing and makes no system call but its sleep: it copies each sample into the
// ring and, at the end, publishes its result with a release store. The writer polls the rings
// every 2 ms and hands the sink batches of `batch_rows` rows (20 = one 20 ms frame at 1 kHz)
// for a real-time run, up to 50 x batch_rows for a fast one. A fast run whose ring is full
// waits for the writer (nothing is lost, it is only slower); a real-time run would wait too,
// which shows as overruns, but needs the writer to stall for 16 s first.
//
// Timing of a real-time run: lateness = wake-up time - deadline, per sample; an overrun is a
// sample whose work ended after its next deadline. Reported as p50 / p99 / max in
// microseconds with the overrun count.
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "server/sample_ring.hpp"
#include "spec/simulate.hpp"

namespace fulcrum::server {

// Where a run's data goes. Called from the manager's writer thread only, in order per run.
class RunSink {
public:
    virtual ~RunSink() = default;
    virtual void on_started(std::int64_t id) = 0;
    // rows x cols doubles, row-major, in the columns of PreparedRun::columns.
    virtual void on_samples(std::int64_t id, std::int64_t first_index, const std::vector<double>& rows,
                            std::size_t cols) = 0;
    // status: "completed", "stopped" or "failed"; result: spec::summarize() plus "timing".
    virtual void on_finished(std::int64_t id, const std::string& status, const nlohmann::json& result,
                             const std::string& error) = 0;
};

struct RunTiming {
    std::int64_t samples = 0, overruns = 0;
    double lateness_p50_us = 0, lateness_p99_us = 0, lateness_max_us = 0;
    bool realtime = false;
    bool fifo = false;  // the loop thread got SCHED_FIFO
    nlohmann::json to_json() const;
};

class RunManager {
public:
    explicit RunManager(RunSink& sink, std::size_t batch_rows = 100);
    ~RunManager();  // stops every run (input to zero, status stopped) and joins
    RunManager(const RunManager&) = delete;
    RunManager& operator=(const RunManager&) = delete;

    // Starts a validated run under `id`; the loop thread starts at once.
    void start(std::int64_t id, spec::PreparedRun run, bool realtime);
    // Asks a running run to stop; false when its loop has ended or the id is unknown.
    bool stop(std::int64_t id);
    // True until the run's end (status, result) has reached the sink.
    bool running(std::int64_t id) const;
    std::size_t active() const;
    // Stops every run and waits for their data to reach the sink.
    void stop_all();

private:
    struct Run {
        std::int64_t id = 0;
        bool realtime = false;
        std::thread thread;
        std::unique_ptr<SampleRing> ring;
        std::atomic<bool> stop{false};
        std::atomic<bool> done{false};  // the loop has ended; status/error/result are set
        std::string status, error;
        nlohmann::json result;
        bool started_sent = false;      // writer thread only
    };
    void loop(spec::PreparedRun run, Run& state);
    void writer();
    // Hands what `r` has waiting to the sink; true once its end has been delivered.
    bool drain(Run& r);

    RunSink& sink_;
    std::size_t batch_rows_;
    mutable std::mutex mutex_;          // runs_, quit_; never taken by a loop thread
    std::condition_variable cv_;        // wakes the writer (start, quit) and stop_all (a run delivered)
    std::map<std::int64_t, std::shared_ptr<Run>> runs_;  // until the writer has delivered the end
    bool quit_ = false;
    std::thread writer_;
};

}  // namespace fulcrum::server
