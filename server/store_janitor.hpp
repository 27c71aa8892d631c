#pragma once
// The run store's background work, off the network threads and never in a run's path:
//   - crash recovery: the runs the store found `running` at open (the process died), and
//     interrupted runs an earlier recovery did not finish, are scored from their stored samples, one run at a time (memory: one run's rows, refused
//     past max_samples_per_run), after the server listens; their `finished` becomes the time
//     of their last stored sample and their timing says what is known;
//   - deleting: a deleted run is hidden at once (RunStore::mark_deleting) and queued here;
//     once its loop has stopped, its sample chunks go in bounded transactions
//     (kPurgeChunks a step, the store's mutex released between steps), then the freed pages
//     go back to the file system (incremental vacuum, kReclaimPages a step) and the WAL is
//     truncated. Runs left half-deleted by a restart are resumed.
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

#include "db/run_store.hpp"

namespace fulcrum::server {

class StoreJanitor {
public:
    static constexpr std::int64_t kPurgeChunks = 32;    // sample chunks per delete transaction
    static constexpr std::int64_t kReclaimPages = 128;  // 64 KiB pages per vacuum step (8 MiB)

    // `busy(id)`: the run is still in the run manager (its loop may still write); a deleted run
    // is purged once this is false. Starts the thread.
    StoreJanitor(db::RunStore& store, std::function<bool(std::int64_t)> busy, std::int64_t max_recovery_rows);
    ~StoreJanitor();  // stops after the current step and joins
    StoreJanitor(const StoreJanitor&) = delete;
    StoreJanitor& operator=(const StoreJanitor&) = delete;

    // Queues a run marked deleting for purging.
    void purge(std::int64_t id);
    // Waits until recovery is done and nothing is queued (tests, shutdown); false on timeout.
    bool idle(double timeout_s);

private:
    void run();
    void recover(std::int64_t id);
    void purge_now(std::int64_t id);
    // Sleeps a little between steps; false when asked to quit.
    bool pause(int ms);

    db::RunStore& store_;
    std::function<bool(std::int64_t)> busy_;
    std::int64_t max_recovery_rows_;
    std::mutex mutex_;
    std::condition_variable cv_;
    std::deque<std::int64_t> queue_;
    std::vector<std::int64_t> recover_;
    bool working_ = true;  // recovering, or purging one run
    bool quit_ = false;
    std::thread thread_;
};

}  // namespace fulcrum::server
