#pragma once
// Identification jobs on the lab server (docs/api.md, "Identification"):
//   POST /api/identify              the `fulcrum identify` spec, data from stored runs
//                                   ({"run_id": N}) -> 202 {id, status: running}; every bad
//                                   field is a 400 before anything runs
//   GET  /api/identify              newest first, ?limit=&offset=
//   GET  /api/identify/{id}         status, spec, the runs it used, result (the report of
//                                   `fulcrum identify`), error, and while it runs its progress
//   POST /api/identify/{id}/cancel  202; the search stops after the iteration in progress and
//                                   the job ends `cancelled` with the estimate so far
//   WS   /ws/identify/{id}          {"type": "iteration", "iteration", "cost", "gradient_norm"}
//                                   per iteration (those before the client joined replayed
//                                   first), then {"type": "done", "status", "result" | "error"}
// One job at a time (Config::max_identify_jobs, 1: Ceres takes both cores); another is a 429.
// Each job runs on a thread of its own, never on the network threads; its row in the store
// says `running` until it ends, and a server that dies meanwhile leaves it `interrupted`.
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
    ~IdentifyJobs();  // cancels every job and joins it
    IdentifyJobs(const IdentifyJobs&) = delete;
    IdentifyJobs& operator=(const IdentifyJobs&) = delete;

    void add_routes();
    void cancel_all();

private:
    struct Job {
        std::int64_t id = 0;
        std::atomic<bool> cancel{false}, finished{false};
        std::mutex mutex;                      // guards iterations
        std::vector<nlohmann::json> iterations;  // one message each, as sent
        std::thread thread;
    };
    nlohmann::json row_json(const db::IdentificationRow& row, bool with_result) const;
    void reap_finished();  // joins the threads of jobs that ended (under jobs_mutex_)
    std::shared_ptr<Job> find_job(std::int64_t id);  // running or not yet joined; null: none
    void run(std::shared_ptr<Job> job, std::shared_ptr<struct PreparedJob> prepared);

    Server& server_;
    db::RunStore& store_;
    std::mutex jobs_mutex_;
    std::map<std::int64_t, std::shared_ptr<Job>> jobs_;  // running, or ended and not yet joined
};

}  // namespace fulcrum::server
