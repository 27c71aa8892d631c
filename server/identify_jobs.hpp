#pragma once
// Identification jobs on the lab server (docs/api.md, "Identification"):
//   POST /api/identify              the `fulcrum identify` spec, data from stored runs
//                                   ({"run_id": N}) -> 202 {id, status: running}; every bad
//                                   field is a 400 before anything runs
//   GET  /api/identify              newest first, ?limit=&offset=
//   GET  /api/identify/{id}         status, spec, the runs it used, result (the report of
//                                   `fulcrum identify`), error, and while it runs its progress
//   POST /api/identify/{id}/cancel  202; the work stops within a model substep and the job
//                                   ends `cancelled` with the estimate so far (no fits)
//   WS   /ws/identify/{id}          {"type": "iteration", "iteration", "cost", "gradient_norm"}
//                                   per iteration (those before the client joined replayed
//                                   first), then {"type": "done", "status", "result" | "error"}
// One job at a time (Config::max_identify_jobs, 1: Ceres takes both cores); another is a 429.
// Each job runs on a thread of its own, never on the network threads; its row in the store
// says `running` until it ends. A server that stops (cancel_all) ends it `interrupted` within
// a model substep, with the estimate so far; one that dies leaves it `running` in the file,
// which the next start marks `interrupted`. A store that is busy when a job ends is retried
// every 100 ms for kStoreRetry (5 s; 1 s once the server stops); a result it never takes ends
// the job `failed` in memory (GET and the WebSocket's done say so, with the result), so no
// job is left `running`. A busy store answers POST 503 `busy`, as the runs API does.
#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>
#include <vector>

#include "db/run_store.hpp"
#include "server/server.hpp"

namespace fulcrum::server {

class IdentifyJobs {
public:
    IdentifyJobs(Server& server, db::RunStore& store);
    ~IdentifyJobs();  // cancels every job (as cancel_all) and joins it
    IdentifyJobs(const IdentifyJobs&) = delete;
    IdentifyJobs& operator=(const IdentifyJobs&) = delete;

    void add_routes();
    // The server stops: every job is cancelled (it ends `interrupted` within a model substep)
    // and new ones are refused (503). Waits (at most 2 s) for the jobs to have sent their
    // done frames, so none is sent while the server closes its sessions.
    void cancel_all();

private:
    struct Job {
        std::int64_t id = 0;
        // cancel: the user's or the server's (read inside every model substep); stopping: the
        // server's, so the job ends `interrupted`, not `cancelled`.
        std::atomic<bool> cancel{false}, stopping{false}, finished{false};
        std::atomic<bool> returned{false};       // run() is over, its done frame sent (cancel_all waits for it)
        std::mutex mutex;                        // guards iterations and the end below
        std::vector<nlohmann::json> iterations;  // one message each, as sent
        // Once finished: the end as the job's clients see it; stored == false when the store
        // never took it (then the store's row still says running until the next start).
        std::string status, error;
        nlohmann::json result;
        bool stored = true;
        std::thread thread;
    };
    nlohmann::json row_json(const db::IdentificationRow& row, bool with_result);
    void reap_finished();  // joins the threads of jobs that ended and were stored (under jobs_mutex_)
    std::shared_ptr<Job> find_job(std::int64_t id);  // running, or ended and not yet joined; null: none
    void run(std::shared_ptr<Job> job, std::shared_ptr<struct PreparedJob> prepared);
    // The job's end into the store, retried while it is busy; false when it never took it.
    bool store_end(Job& job, const std::string& status, const nlohmann::json& result, const std::string& error,
                   std::string& why);
    std::size_t running_jobs() const;  // under jobs_mutex_

    Server& server_;
    db::RunStore& store_;
    std::mutex jobs_mutex_;
    std::map<std::int64_t, std::shared_ptr<Job>> jobs_;  // running, or ended and not yet joined
    bool stopping_ = false;                              // cancel_all was called (under jobs_mutex_)
};

}  // namespace fulcrum::server
