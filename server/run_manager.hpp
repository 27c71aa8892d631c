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
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "core/runtime/recording.hpp"
#include "requests/run_request.hpp"

namespace fulcrum::server {

// What a sink throws when it cannot take the data now but may soon (the database is busy or
// locked by another process): the manager keeps the rows (they are in the run's recording)
// and offers them again. Any other exception from a sink is permanent (disk full, I/O error):
// the manager stops the run (input to zero) and ends it `failed` with the reason, its stored
// rows kept and scored.
class SinkBusy : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

// Where a run's data goes. Called from the manager's writer thread only, in order per run.
// A call that throws is made again, with the same arguments, until it returns (on_samples
// after a permanent failure is not: the run ends there).
class RunSink {
public:
    virtual ~RunSink() = default;
    virtual void on_started(std::int64_t id) = 0;
    // rows x cols doubles, row-major, in the run's SampleLayout; valid during the call.
    virtual void on_samples(std::int64_t id, std::int64_t first_index, const double* rows, std::int64_t n_rows,
                            std::size_t cols) = 0;
    // status: "completed", "stopped" or "failed"; result: requests::summarize() plus "timing"
    // (summarized over the rows the sink took, when a permanent failure ended the run).
    virtual void on_finished(std::int64_t id, const std::string& status, const nlohmann::json& result,
                             const std::string& error) = 0;
    // The manager gave up on delivering the run's end (on_finished kept failing for
    // RunManager::kEndRetryS, or stop_all's wait ran out): `why` is the last failure. The run
    // is no longer the manager's (running() is false); the sink says what was lost, once.
    virtual void on_end_lost(std::int64_t id, const std::string& status, const nlohmann::json& result,
                             const std::string& error, const std::string& why) = 0;
};

class RunManager {
public:
    // How long a run's end (on_finished) is offered again, every second, when the sink fails
    // permanently (a full disk) before it is given up (on_end_lost).
    static constexpr double kEndRetryS = 10.0;
    // How long stop_all waits for the runs' data to reach the sink before it gives up on
    // those the sink cannot take (their ends go to on_end_lost, their untaken rows are lost).
    static constexpr double kShutdownWaitS = 2.0;

    explicit RunManager(RunSink& sink, std::size_t batch_rows = 100);
    ~RunManager();  // stops every run (input to zero, status stopped) and joins
    RunManager(const RunManager&) = delete;
    RunManager& operator=(const RunManager&) = delete;

    // Starts a validated run under `id` (real-time when run.options.realtime); the loop thread
    // starts at once. Throws (std::bad_alloc, std::system_error) when its recording or thread
    // cannot be had; nothing is started then.
    void start(std::int64_t id, requests::PreparedRun run);
    // What admission control needs: runs in the manager, real-time ones, bytes of recordings.
    struct Load {
        std::size_t runs = 0, realtime_runs = 0;
        std::size_t recording_bytes = 0;
    };
    Load load() const;
    // The bytes a run's recording takes (Recording's rows x width doubles).
    static std::size_t recording_bytes(const requests::PreparedRun& run);
    // Asks a running run to stop; false when its loop has ended or the id is unknown.
    bool stop(std::int64_t id);
    // True until the run's end (status, result) has reached the sink.
    bool running(std::int64_t id) const;
    std::size_t active() const;
    // Stops every run and waits, at most about timeout_s (+ 1 s for the writer's last pass),
    // for their data to reach the sink; past it, a run whose loop has ended but whose data
    // the sink keeps refusing is given up (on_end_lost). Never waits forever on the sink.
    void stop_all(double timeout_s = kShutdownWaitS);

private:
    struct Run {
        std::int64_t id = 0;
        bool realtime = false;
        std::size_t bytes = 0;           // of its recording
        requests::PreparedRun prepared;  // the loop thread's until done, then the writer's
        std::thread thread;
        std::unique_ptr<core::Recording> recording;
        std::atomic<bool> stop{false};
        std::atomic<bool> done{false};  // the loop has ended; status/error/result are set
        std::string status, error;
        nlohmann::json result;
        // Writer thread only:
        bool started_sent = false;
        std::int64_t delivered = 0;  // rows the sink took
        bool sink_failed = false;    // a permanent failure: no more rows are offered
        std::string sink_error;
        bool final_ready = false;  // status/result adjusted for a sink failure
        bool busy = false;         // the sink said busy and has not taken a call since
        bool end_failed = false;   // on_finished failed (logged once)
        std::string last_failure;  // what the sink said last, for on_end_lost
        std::chrono::steady_clock::time_point busy_since, next_try, end_failed_since;
    };
    void loop(Run& state);
    void writer();
    // Hands what `r` has waiting to the sink; true once its end has been delivered. Throws
    // what the sink throws.
    bool drain(Run& r);
    // After a call to the sink for `r` threw: retry later, or end the run.
    void sink_failed(Run& r, const std::exception* e, bool busy);
    // True when `r` (its loop ended) is to be given up: its end failed for kEndRetryS, or
    // stop_all ran out of time while the sink refused it.
    bool give_up(const Run& r, std::chrono::steady_clock::time_point now) const;
    // Hands the end of a run given up to the sink's on_end_lost (which must not throw; a
    // throw is logged).
    void abandon(Run& r);

    RunSink& sink_;
    std::size_t batch_rows_;
    mutable std::mutex mutex_;    // runs_, quit_; never taken by a loop thread
    std::condition_variable cv_;  // wakes the writer (start, quit) and stop_all (a run delivered)
    std::map<std::int64_t, std::shared_ptr<Run>> runs_;  // until the writer has delivered the end
    bool quit_ = false;
    std::atomic<bool> giving_up_{false};  // stop_all's wait ran out
    std::thread writer_;
};

}  // namespace fulcrum::server
