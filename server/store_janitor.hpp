#pragma once
// The run store's background work, off the network threads and never in a run's path:
//   - crash recovery: the runs the store found `running` at open (the process died), and
//     interrupted runs an earlier recovery did not finish, are scored from their stored samples, one run at a time
//     (memory: one run's rows, refused past max_samples_per_run), after the server listens; their `finished` becomes
//     the time of their last stored sample and their timing says what is known;
//   - deleting: a deleted run is hidden at once (RunStore::mark_deleting) and queued here;
//     once its loop has stopped, its sample chunks go in bounded transactions
//     (kPurgeChunks a step, the store's mutex released between steps), then the freed pages
//     go back to the file system (incremental vacuum, kReclaimPages a step) and the WAL is
//     truncated. Runs left half-deleted by a restart are resumed; a purge that fails (a full
//     disk the ballast did not cover) is tried again every kRetryS;
//   - space, every second when idle: a store opened read-only (a full disk) is made writable
//     once space returns (RunStore::try_writable), and the runs it then marks interrupted are
//     recovered; a released ballast is made again; then the owner's `tick` (the lab stores
//     the ends of runs it could not store).
#include <chrono>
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
    static constexpr double kRetryS = 5.0;              // a failed purge is tried again after this

    // `busy(id)`: the run is still in the run manager (its loop may still write); a deleted run
    // is purged once this is false. Starts the thread.
    // `tick`: called from the janitor's thread about once a second while it is idle (may be
    // empty; must not throw).
    StoreJanitor(db::RunStore& store, std::function<bool(std::int64_t)> busy, std::int64_t max_recovery_rows,
                 std::function<void()> tick = {});
    ~StoreJanitor();  // stops after the current step and joins
    StoreJanitor(const StoreJanitor&) = delete;
    StoreJanitor& operator=(const StoreJanitor&) = delete;

    // Queues a run marked deleting for purging.
    void purge(std::int64_t id);
    // Waits until recovery is done and nothing is queued (tests, shutdown); false on timeout.
    bool idle(double timeout_s);

private:
    void run();
    // Recovers each run of recover_ (logging what could not be).
    void recover_all();
    void recover(std::int64_t id);
    // The idle work of the header comment, without the lock.
    void maintain();
    void purge_now(std::int64_t id);
    // Reclaims the free pages in steps, smaller ones when the disk is full.
    void reclaim_all();
    // Sleeps a little between steps; false when asked to quit.
    bool pause(int ms);

    db::RunStore& store_;
    std::function<bool(std::int64_t)> busy_;
    std::int64_t max_recovery_rows_;
    std::mutex mutex_;
    std::condition_variable cv_;
    std::deque<std::int64_t> queue_;
    std::vector<std::int64_t> recover_;
    std::function<void()> tick_;
    std::vector<std::int64_t> failed_;                  // purges to try again (thread only)
    std::chrono::steady_clock::time_point retry_at_{};  // when to try them
    bool working_ = true;                               // recovering, or purging one run
    bool quit_ = false;
    std::thread thread_;
};

}  // namespace fulcrum::server
