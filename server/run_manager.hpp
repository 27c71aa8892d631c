#pragma once
// Runs experiments for the server, each on its own loop thread (core/runtime/runner: read,
// compute, write, sleep to the absolute deadline when real-time), and hands their samples to a
// sink (the SQLite store, the WebSocket fan-out) from one writer thread, so a slow disk or
// client never delays a loop.
//
// Hand-over: each run records every sample once, into its core::Recording (allocated and
// touched before the first sample). The loop publishes each row with a release store; the
// writer polls every 2 ms and passes the sink pointers straight into the recording, in batches
// of `batch_rows` rows (20 = one 20 ms frame at 1 kHz) for a real-time run and up to
// 500 x batch_rows for a fast one (10,000-row SQLite transactions: a 600 s fast run is stored
// in half the time of 1,000-row ones). Nothing is copied and nothing waits: a slow sink only
// makes the writer lag behind the loop.
//
// Safe stop: the runner holds each rig in a RigSession, so the last command a rig gets is
// zero on every way out: the run's end, stop(), stop_all() (server shutdown), the destructor,
// a rig error, an exception, an overrun stop.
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

#include "core/runtime/recording.hpp"
#include "requests/run_request.hpp"

namespace fulcrum::server {

// Where a run's data goes. Called from the manager's writer thread only, in order per run.
class RunSink {
public:
    virtual ~RunSink() = default;
    virtual void on_started(std::int64_t id) = 0;
    // rows x cols doubles, row-major, in the run's SampleLayout; valid during the call.
    virtual void on_samples(std::int64_t id, std::int64_t first_index, const double* rows, std::int64_t n_rows,
                            std::size_t cols) = 0;
    // status: "completed", "stopped" or "failed"; result: requests::summarize() plus "timing".
    virtual void on_finished(std::int64_t id, const std::string& status, const nlohmann::json& result,
                             const std::string& error) = 0;
};

class RunManager {
public:
    explicit RunManager(RunSink& sink, std::size_t batch_rows = 100);
    ~RunManager();  // stops every run (input to zero, status stopped) and joins
    RunManager(const RunManager&) = delete;
    RunManager& operator=(const RunManager&) = delete;

    // Starts a validated run under `id` (real-time when run.options.realtime); the loop thread
    // starts at once.
    void start(std::int64_t id, requests::PreparedRun run);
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
        std::unique_ptr<core::Recording> recording;
        std::atomic<bool> stop{false};
        std::atomic<bool> done{false};  // the loop has ended; status/error/result are set
        std::string status, error;
        nlohmann::json result;
        bool started_sent = false;      // writer thread only
        std::int64_t delivered = 0;     // writer thread only: rows handed to the sink
    };
    void loop(requests::PreparedRun run, Run& state);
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
