#pragma once
// The lab: the run store, the run manager and the runs API on one server.
//   POST   /api/runs                    the simulate spec + "realtime" (bool) + "name" -> 201 {id, status}
//   GET    /api/runs                    newest first; ?limit=&offset=&plant=&status=
//   GET    /api/runs/{id}               spec, status, K, timing, metrics, samples, stream
//   PATCH  /api/runs/{id}               {"name": "..."}: renames the run
//   POST   /api/runs/{id}/stop          409 when the run is not running
//   DELETE /api/runs/{id}               stops it first when running
//   GET    /api/runs/{id}/samples.csv   the CSV of fulcrum simulate --csv (attachment)
//   WS     /ws/runs/{id}[?from=start|now]
//          {"type": "samples", "first_index": k, "layout": [{name, unit, role}], "t": [...],
//           "<column>": [...]} batches, then
//          {"type": "done", "status": ..., "metrics": {...}}, then the server closes.
//          from=start (default) replays the stored samples first (1000-row frames), then
//          follows live; every row arrives once, in order. A slow client gets
//          {"type": "dropped", ...} notices instead of the frames it could not take.
// On start, runs the store found `running` (the process died) become `interrupted`, and
// their metrics are computed from the samples that were written.
#include <map>
#include <memory>
#include <mutex>
#include <string>

#include "db/run_store.hpp"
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

    void on_started(std::int64_t id) override;
    void on_samples(std::int64_t id, std::int64_t first_index, const double* rows, std::int64_t n_rows,
                    std::size_t cols) override;
    void on_finished(std::int64_t id, const std::string& status, const nlohmann::json& result,
                     const std::string& error) override;

private:
    void add_routes();
    void recover_interrupted();
    nlohmann::json row_json(const db::RunRow& row) const;

    Server& server_;
    std::unique_ptr<db::RunStore> store_;
    std::unique_ptr<RunManager> manager_;
    // What the fan-out needs of a run while it is in the manager: its column meta.
    struct LiveRun {
        nlohmann::json layout;             // [{name, unit, role}], sent with every samples frame
        std::vector<std::string> columns;  // the names, in layout order
    };
    std::mutex live_mutex_;
    std::map<std::int64_t, std::shared_ptr<const LiveRun>> live_;
};

}  // namespace fulcrum::server
