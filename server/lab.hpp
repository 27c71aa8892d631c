#pragma once
// The lab: the run store, the run manager and the runs API on one server.
//   POST   /api/runs                    the simulate spec + "realtime" (bool) + "name" -> 201 {id, status}
//   GET    /api/runs                    newest first; ?limit=&offset=&plant=&status=
//   GET    /api/runs/{id}               spec, status, K, timing, metrics, samples, stream
//   PATCH  /api/runs/{id}               {"name": "..."}: renames the run
//   POST   /api/runs/{id}/stop          409 when the run is not running
//   DELETE /api/runs/{id}               hides it at once (stopping it when running); its
//                                        samples are purged in the background (StoreJanitor)
//   GET    /api/runs/{id}/samples.csv   the CSV of fulcrum simulate --csv (attachment)
//   GET    /api/rigs                    the physical rigs (fulcrum serve --rig): state idle,
//                                        running or fault (latched in the store: it survives
//                                        a restart), the live link statistics
//   GET    /api/rigs/{id}                one of them
//   POST   /api/rigs/{id}/reset          clears a latched fault, in the store first (409 while
//                                        a run holds it; 503/507 when the store cannot take it)
//   POST   /api/runs/import             a measured run from CSV (server/run_import.hpp)
//   ...    /api/identify, /ws/identify   identification jobs (server/identify_jobs.hpp)
//   WS     /ws/runs/{id}[?from=start|now]
//          {"type": "samples", "first_index": k, "layout": [{name, unit, role}], "t": [...],
//           "<column>": [...]} batches, then
//          {"type": "done", "status": ..., "metrics": {...}}, then the server closes.
//          from=start (default) replays the stored samples first (1000-row frames), then
//          follows live; every row arrives once, in order. A slow client gets
//          {"type": "dropped", ...} notices instead of the frames it could not take.
// On start, runs the store found `running` (the process died) become `interrupted`, and
// their metrics are computed in the background from the samples that were written.
//
// Admission (POST /api/runs), limits from server::Config (docs/api.md): a name past
// max_name_bytes (checked before the spec), a real-time dt_s under min_realtime_dt_s or more than max_samples_per_run
// samples is a 400 naming the field; max_runs or max_realtime_runs running is a 429; a
// recording past max_recording_bytes (with the runs in progress) is a 503; samples the disk
// (less disk_reserve_bytes) or max_db_bytes cannot hold are a 507. A store that is busy
// (another process holds it) is a 503, full a 507.
//
// Faults while a run is stored (RunSink): a busy store is retried without losing rows; a
// permanent failure (disk full) ends the run `failed` with the reason, its stored samples kept
// and scored, the input zeroed. A run's end the store cannot take for RunManager::kEndRetryS
// (or at shutdown, past RunManager::kShutdownWaitS) is kept here: the run shows as
// `interrupted` with the reason, and its real end is stored once the disk has room (the next
// start marks it interrupted otherwise).
//
// Space (db::RunStore::set_space): disk_reserve_bytes and store_ballast_bytes from the
// config; GET /api/store says {"store": "ok" | "read_only", "reason", "free_bytes",
// "reserve_bytes", "ballast_bytes", "ballast_held"}. A store opened on a full disk is
// read-only (writes 507) until space returns; the janitor then makes it writable.
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>

#include "db/run_store.hpp"
#include "server/rig_registry.hpp"
#include "server/run_manager.hpp"
#include "server/server.hpp"

namespace fulcrum::server {

class Lab : public RunSink {
public:
    // Opens the store, recovers interrupted runs, and adds the routes to `server` (before
    // server.start()).
    Lab(Server& server, const std::string& db_path);
    ~Lab() override;
    // Stops every run (input to zero; status stopped) and waits until it is stored.
    void stop_all();
    db::RunStore& store() { return *store_; }
    // Waits until crash recovery and queued deletes are done; false on timeout (tests).
    bool maintenance_idle(double timeout_s);

    void on_started(std::int64_t id) override;
    void on_samples(std::int64_t id, std::int64_t first_index, const double* rows, std::int64_t n_rows,
                    std::size_t cols) override;
    void on_finished(std::int64_t id, const std::string& status, const nlohmann::json& result,
                     const std::string& error) override;
    void on_end_lost(std::int64_t id, const std::string& status, const nlohmann::json& result, const std::string& error,
                     const std::string& why) override;

private:
    void add_routes();
    // Answers 400/429/503/507 for a run the limits refuse (see the header comment).
    void admit(const requests::PreparedRun& run);
    nlohmann::json row_json(const db::RunRow& row) const;
    // The store's row, with the end of a run whose end could not be stored (lost_ends_).
    std::optional<db::RunRow> get_run(std::int64_t id);
    void apply_lost_end(db::RunRow& row) const;
    // Stores the ends kept in lost_ends_ (the janitor's tick); those it cannot stay.
    void store_lost_ends();
    nlohmann::json store_json();

    Server& server_;
    std::unique_ptr<db::RunStore> store_;
    std::unique_ptr<RunManager> manager_;
    std::unique_ptr<class StoreJanitor> janitor_;
    std::unique_ptr<class IdentifyJobs> identify_;
    RigRegistry rigs_;
    std::mutex admit_mutex_;  // admission and start, as one step
    // What the fan-out needs of a run while it is in the manager: its column meta.
    struct LiveRun {
        nlohmann::json layout;             // [{name, unit, role}], sent with every samples frame
        std::vector<std::string> columns;  // the names, in layout order
    };
    std::mutex live_mutex_;
    std::map<std::int64_t, std::shared_ptr<const LiveRun>> live_;
    // Ends of runs the store could not take (on_end_lost), until it can.
    struct LostEnd {
        std::string status, error, why;
        nlohmann::json result;
    };
    mutable std::mutex lost_mutex_;
    std::map<std::int64_t, LostEnd> lost_ends_;
    std::set<std::int64_t> metrics_failed_;  // runs whose metrics failed to store (logged once)
};

}  // namespace fulcrum::server
