#include "server/lab.hpp"

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <sstream>
#include <thread>

#include "core/log/logger.hpp"
#include "core/runtime/csv_writer.hpp"
#include "db/sqlite/error.hpp"
#include "requests/design.hpp"
#include "requests/json_io.hpp"
#include "requests/limits.hpp"
#include "server/identify_jobs.hpp"
#include "server/route_params.hpp"
#include "server/run_import.hpp"
#include "server/shared_state.hpp"
#include "server/store_janitor.hpp"

namespace fulcrum::server {

namespace {

std::string topic(std::int64_t id) { return "run:" + std::to_string(id); }

// Rows per replayed frame: 1 s at 1 kHz, about 250 KB of JSON.
constexpr std::int64_t kReplayRows = 1000;

std::int64_t run_id(const Params& p) { return id_param(p, "run"); }

// One WebSocket "samples" message: the column meta, then t and each column as arrays.
std::string samples_message(const nlohmann::json& layout, const std::vector<std::string>& columns, std::int64_t first,
                            const double* rows, std::size_t n_rows, std::size_t cols) {
    nlohmann::json m = {{"type", "samples"}, {"first_index", first}, {"layout", layout}};
    for (std::size_t c = 0; c < cols && c < columns.size(); ++c) {
        std::vector<double> col(n_rows);
        for (std::size_t r = 0; r < n_rows; ++r) col[r] = rows[r * cols + c];
        m[columns[c]] = std::move(col);
    }
    return json_body(m);
}

Frame done_frame(const std::string& status, const nlohmann::json& metrics, const std::string& error) {
    nlohmann::json done = {{"type", "done"}, {"status", status}, {"metrics", metrics}};
    if (!error.empty()) done["error"] = error;
    Frame f;
    f.kind = Frame::Kind::done;
    f.text = std::make_shared<const std::string>(json_body(done));
    return f;
}

// Where a run's samples came from, by its spec: an imported file ("source"), a rig (its
// driver), else the simulator.
std::string source_of(const nlohmann::json& spec) {
    if (!spec.is_object()) return "simulated";
    if (spec.contains("source") && spec["source"].is_string()) return spec["source"].get<std::string>();
    if (spec.contains("rig") && spec["rig"].is_object()) return spec["rig"].value("driver", std::string("simulated"));
    return "simulated";
}

std::string mib(double bytes) {
    char b[32];
    std::snprintf(b, sizeof b, "%.1f MiB", bytes / (1024.0 * 1024.0));
    return b;
}

// A new run's (or import's) samples of `bytes` (rows x columns x 8) against the disk, less
// disk_reserve_bytes, and max_db_bytes: a 507 when they would not fit.
void admit_storage(db::RunStore& store, const Config& c, std::size_t bytes) {
    // Stored as 8-byte doubles in 64 KiB pages, about a tenth more with the chunk records.
    const double stored = static_cast<double>(bytes) * 1.1 + (1 << 20);
    // The store's own check first (a read-only store, the reserve, a released ballast), then
    // the disk as this estimate sees it.
    try {
        store.check_reserve(static_cast<std::uint64_t>(stored), "store a run's samples");
    } catch (const db::Error& e) {
        // An admission's answer, for the import route too (outside the runs' store_guarded).
        if (e.full()) throw HttpError{507, e.what(), "", "storage"};
        throw;
    }
    const std::uint64_t free_disk = store.disk_available_bytes();
    if (free_disk != UINT64_MAX && static_cast<double>(free_disk) < stored + static_cast<double>(c.disk_reserve_bytes))
        throw HttpError{507,
                        "the disk holding the database has " + mib(static_cast<double>(free_disk)) +
                            " free; this run's samples need about " + mib(stored) + " and " +
                            mib(static_cast<double>(c.disk_reserve_bytes)) +
                            " are kept free (limit disk_reserve_bytes)",
                        "", "storage"};
    if (c.max_db_bytes) {
        const std::uint64_t used = store.used_bytes();
        if (static_cast<double>(used) + stored > static_cast<double>(c.max_db_bytes))
            throw HttpError{507,
                            "the database holds " + mib(static_cast<double>(used)) + " of its " +
                                mib(static_cast<double>(c.max_db_bytes)) +
                                " (limit max_db_bytes); this run's samples "
                                "need about " +
                                mib(stored) + ": delete old runs first",
                            "", "storage"};
    }
}

}  // namespace

void Lab::admit(const requests::PreparedRun& run) {
    const Config& c = server_.config();
    const std::int64_t samples = run.samples();
    if (samples > c.max_samples_per_run)
        throw HttpError{400,
                        "duration_s / dt_s would record " + std::to_string(samples) + " samples; at most " +
                            std::to_string(c.max_samples_per_run) +
                            " are kept per run (limit max_samples_per_run): shorten the run or lengthen dt_s",
                        "duration_s", "too_large"};
    if (run.options.realtime && run.dt_s < c.min_realtime_dt_s)
        throw HttpError{400,
                        "dt_s = " + std::to_string(run.dt_s) + " s is too short for a real-time run: at least " +
                            std::to_string(c.min_realtime_dt_s) +
                            " s (limit min_realtime_dt_s); a fast "
                            "(\"realtime\": false) run may use any dt_s",
                        "dt_s", "value"};
    const RunManager::Load load = manager_->load();
    if (load.runs >= c.max_runs)
        throw HttpError{429,
                        std::to_string(load.runs) +
                            " runs are in progress, the most at once (limit max_runs); "
                            "wait for one to end or stop one",
                        "", "busy"};
    if (run.options.realtime) {
        const std::size_t cores = std::max(1u, std::thread::hardware_concurrency());
        const std::size_t rt_cap = c.max_realtime_runs ? c.max_realtime_runs : std::max<std::size_t>(1, cores - 1);
        if (load.realtime_runs >= rt_cap)
            throw HttpError{429,
                            std::to_string(load.realtime_runs) + " real-time runs are in progress, the most this " +
                                std::to_string(cores) + "-core machine holds (limit max_realtime_runs = " +
                                std::to_string(rt_cap) + "); a fast run (\"realtime\": false) may start",
                            "realtime", "busy"};
    }
    const std::size_t bytes = RunManager::recording_bytes(run);
    if (load.recording_bytes + bytes > c.max_recording_bytes)
        throw HttpError{503,
                        "this run's recording needs " + mib(static_cast<double>(bytes)) +
                            " and the runs in progress hold " + mib(static_cast<double>(load.recording_bytes)) +
                            " of the " + mib(static_cast<double>(c.max_recording_bytes)) +
                            " allowed (limit max_recording_bytes); wait for a run to end or shorten this one",
                        "", "memory"};
    admit_storage(*store_, c, bytes);
}

Lab::Lab(Server& server, const std::string& db_path)
    : server_(server),
      store_(std::make_unique<db::RunStore>(db_path)),
      rigs_(server.config().serial_ports, store_.get()) {
    if (server_.config().max_db_bytes) store_->set_max_bytes(server_.config().max_db_bytes);
    store_->set_space(server_.config().disk_reserve_bytes, server_.config().store_ballast_bytes);
    if (store_->read_only())
        log::warn("lab", "the run store is read-only: " + store_->read_only_reason() +
                             "; runs and imports are refused (507) until space is freed on its disk; reads work");
    manager_ = std::make_unique<RunManager>(*this, 20);  // 20 samples = 20 ms at 1 kHz per frame
    // Recovery and purges run in the background: the server listens at once.
    janitor_ = std::make_unique<StoreJanitor>(
        *store_, [this](std::int64_t id) { return manager_->running(id); }, server_.config().max_samples_per_run,
        [this] {
            store_lost_ends();
            rigs_.store_pending();  // rig states a run's end could not store (logged when lost)
        });
    identify_ = std::make_unique<IdentifyJobs>(server_, *store_);
    add_routes();
}

Lab::~Lab() {
    stop_all();
    identify_.reset();  // cancels and joins its jobs, which read the store
    janitor_.reset();
    // The runs stopped above released their rigs; what the store could not take is lost now.
    if (const std::size_t unstored = rigs_.store_pending())
        log::error("lab", std::to_string(unstored) +
                              " rig state(s) could not be stored before the server stopped (logged above): the next "
                              "start shows those rigs as the store last had them; check them before running");
}

bool Lab::maintenance_idle(double timeout_s) { return janitor_->idle(timeout_s); }

void Lab::stop_all() {
    // Both at once: a job ends within a model substep, a run within a sample, and each then
    // waits a bounded time for the store (RunManager::kShutdownWaitS + 1 s, the jobs' 2 s).
    // Overlapped, the whole stop stays inside fulcrum serve's 4 s deadline after the signal.
    std::thread jobs([this] {
        if (identify_) identify_->cancel_all();
    });
    if (manager_) manager_->stop_all();
    jobs.join();
}

void Lab::on_started(std::int64_t id) {
    try {
        store_->set_status(id, "running");
    } catch (const db::Error& e) {
        if (e.transient()) throw SinkBusy(e.what());
        throw;
    }
}

void Lab::on_samples(std::int64_t id, std::int64_t first, const double* rows, std::int64_t n, std::size_t cols) {
    // Stored before it is broadcast: a client replaying from the store then never misses a
    // frame it skipped while replaying (see WebSocketRoute). A busy store is the manager's to
    // retry (SinkBusy): these rows come again.
    try {
        store_->append_samples(id, first, rows, n, static_cast<int>(cols));
    } catch (const db::Error& e) {
        if (e.transient()) throw SinkBusy(e.what());
        throw;
    }
    std::shared_ptr<const LiveRun> live;
    {
        std::lock_guard<std::mutex> lock(live_mutex_);
        const auto it = live_.find(id);
        if (it != live_.end()) live = it->second;
    }
    if (!live) return;
    if (server_.state().count(topic(id)) == 0) return;  // nobody watching: no JSON to build
    // A fast run's batches are large (10,000 rows, for SQLite's sake); clients get them in
    // frames of at most kReplayRows, as a replay would.
    for (std::int64_t k = 0; k < n; k += kReplayRows) {
        const std::int64_t piece = std::min(kReplayRows, n - k);
        Frame f;
        f.kind = Frame::Kind::samples;
        f.first_index = first + k;
        f.end_index = first + k + piece;
        f.text = std::make_shared<const std::string>(samples_message(live->layout, live->columns, first + k,
                                                                     rows + k * static_cast<std::int64_t>(cols),
                                                                     static_cast<std::size_t>(piece), cols));
        server_.state().send(topic(id), std::move(f));
    }
}

void Lab::on_finished(std::int64_t id, const std::string& status, const nlohmann::json& result,
                      const std::string& error) {
    // The rig first: a failed run latches its fault even when the store cannot take the end
    // now (this call is then made again, and the rig is released once).
    rigs_.release(id, status, error);
    // The status matters most: when the result cannot be stored (the file is full), the
    // status still is, with the reason.
    std::string stored_error = error;
    try {
        store_->set_result(id, result.value("K", nlohmann::json()), result.value("timing", nlohmann::json()),
                           result.value("metrics", nlohmann::json()));
    } catch (const db::Error& e) {
        if (e.transient()) throw SinkBusy(e.what());
        // Once per run: a full disk makes the manager offer this end again every second.
        bool first = false;
        {
            std::lock_guard<std::mutex> lock(lost_mutex_);
            first = metrics_failed_.insert(id).second;
        }
        if (first) log::error("lab", std::string("the run's metrics could not be stored: ") + e.what(), {0, id});
        stored_error +=
            (stored_error.empty() ? "" : "; ") + std::string("its metrics could not be stored: ") + e.what();
    }
    try {
        store_->set_status(id, status, stored_error);
    } catch (const db::Error& e) {
        if (e.transient()) throw SinkBusy(e.what());
        throw;
    }
    {
        std::lock_guard<std::mutex> lock(live_mutex_);
        live_.erase(id);
    }
    log::info("lab", "run " + status + (error.empty() ? "" : ": " + error), {0, id});
    server_.state().send(topic(id), done_frame(status, result.value("metrics", nlohmann::json()), error));
}

void Lab::on_end_lost(std::int64_t id, const std::string& status, const nlohmann::json& result,
                      const std::string& error, const std::string& why) {
    {
        std::lock_guard<std::mutex> lock(lost_mutex_);
        lost_ends_[id] = LostEnd{status, error, why, result};
    }
    {
        std::lock_guard<std::mutex> lock(live_mutex_);
        live_.erase(id);
    }
    const std::string shown = "the run ended " + status + " but its end could not be stored (" + why +
                              "); it is stored when the disk has room";
    log::error("lab",
               "lost the run's end (" + status + (error.empty() ? "" : ": " + error) +
                   ", its metrics and timing): " + why +
                   "; it shows as interrupted and is stored when the disk has room, else the next start "
                   "marks it interrupted",
               {0, id});
    server_.state().send(topic(id), done_frame("interrupted", result.value("metrics", nlohmann::json()), shown));
}

void Lab::apply_lost_end(db::RunRow& row) const {
    if (db::is_final_status(row.status)) return;
    if (store_->read_only()) {
        // Left running by a process that died; marked interrupted once the disk has room.
        row.error = "the process ended while the run was " + row.status +
                    " (not stored yet: the store is read-only, its disk is full)";
        row.status = "interrupted";
        return;
    }
    std::lock_guard<std::mutex> lock(lost_mutex_);
    const auto it = lost_ends_.find(row.id);
    if (it == lost_ends_.end()) return;
    row.status = "interrupted";
    row.error = "the run ended " + it->second.status + (it->second.error.empty() ? "" : " (" + it->second.error + ")") +
                " but its end could not be stored: " + it->second.why + "; it is stored when the disk has room";
}

std::optional<db::RunRow> Lab::get_run(std::int64_t id) {
    auto row = store_->get(id);
    if (row) apply_lost_end(*row);
    return row;
}

void Lab::store_lost_ends() {
    std::map<std::int64_t, LostEnd> ends;
    {
        std::lock_guard<std::mutex> lock(lost_mutex_);
        ends = lost_ends_;
    }
    for (const auto& [id, end] : ends) {
        try {
            store_->set_result(id, end.result.value("K", nlohmann::json()),
                               end.result.value("timing", nlohmann::json()),
                               end.result.value("metrics", nlohmann::json()));
            store_->set_status(id, end.status, end.error);
        } catch (const db::Error&) {
            continue;  // still full: said once when it was lost; tried again at the next tick
        }
        {
            std::lock_guard<std::mutex> lock(lost_mutex_);
            lost_ends_.erase(id);
        }
        log::info("lab", "the run's end (" + end.status + ") is stored now that the disk has room", {0, id});
    }
}

nlohmann::json Lab::store_json() {
    const bool read_only = store_->read_only();
    const std::uint64_t free_bytes = store_->disk_available_bytes();
    nlohmann::json j = {{"store", read_only ? "read_only" : "ok"},
                        {"path", store_->path()},
                        {"free_bytes", free_bytes == UINT64_MAX ? nlohmann::json() : nlohmann::json(free_bytes)},
                        {"reserve_bytes", server_.config().disk_reserve_bytes},
                        {"ballast_bytes", server_.config().store_ballast_bytes},
                        {"ballast_held", store_->ballast_held()}};
    if (read_only) j["reason"] = store_->read_only_reason();
    {
        std::lock_guard<std::mutex> lock(lost_mutex_);
        j["unstored_ends"] = lost_ends_.size();
    }
    return j;
}

nlohmann::json Lab::row_json(const db::RunRow& stored) const {
    db::RunRow r = stored;
    apply_lost_end(r);
    nlohmann::json j = {
        {"id", r.id},
        {"created", r.created},
        {"name", r.name},
        {"status", r.status},
        {"plant", r.plant},
        {"samples", r.sample_count},
        {"columns", r.columns},
        {"K", r.K},
        {"timing", r.timing},
        {"metrics", r.metrics},
        {"spec", r.spec},
        {"layout", r.layout.is_null() ? requests::layout_json(core::SampleLayout::from_names(r.columns)) : r.layout}};
    j["source"] = source_of(r.spec);
    if (!r.error.empty()) j["error"] = r.error;
    if (r.started) j["started"] = *r.started;
    if (r.finished) j["finished"] = *r.finished;
    return j;
}

void Lab::add_routes() {
    Router& router = server_.router();
    add_import_route(router, *store_, server_.config(),
                     {[this] { return manager_->load().recording_bytes; },
                      [this](std::size_t bytes) { admit_storage(*store_, server_.config(), bytes); }});
    identify_->add_routes();
    router.add(
        "POST", "/api/runs", store_guarded([this](const Request& req, const Params&) {
            nlohmann::json body = parse_json_body(req.body, server_.config().max_json_depth);
            if (!body.is_object()) throw HttpError{400, "the run spec must be a JSON object", "body", "value"};
            if (body.contains("realtime") && !body["realtime"].is_boolean())
                throw HttpError{400, "realtime must be true or false", "realtime", "value"};
            const bool realtime = body.value("realtime", true);
            std::string name;
            if (body.contains("name")) {
                if (!body["name"].is_string()) throw HttpError{400, "name must be a string", "name", "value"};
                name = body["name"].get<std::string>();
                check_name(name, server_.config().max_name_bytes);  // before the spec is walked
            }
            nlohmann::json spec = body;
            spec["realtime"] = realtime;  // the API's default is a real-time run; the request layer's is not
            requests::Limits limits;
            limits.max_states = server_.config().max_states;
            requests::PreparedRun run = requests::prepare_run(spec, limits);  // every bad field fails here, as a 400
            const nlohmann::json layout = requests::layout_json(run.layout);
            // Checked and started as one step: two POSTs at once cannot both take the last slot.
            std::lock_guard<std::mutex> admission(admit_mutex_);
            // The rig first: "in use by run 12" says more than the real-time cap it also hits.
            const std::string rig_port = run.hardware ? run.rig_info.value("port", std::string()) : std::string();
            if (run.hardware) rigs_.check(rig_port);  // 400 undeclared, 409 in use or in fault
            admit(run);
            const std::int64_t id = store_->create_run(name, run.plant->id(), spec, layout);
            if (run.hardware) rigs_.acquire(rig_port, id, run.rig_info, run.link_stats);
            store_->set_result(id, requests::to_json(run.K), nullptr, nullptr);
            {
                auto live = std::make_shared<LiveRun>();
                live->layout = layout;
                live->columns = run.layout.names();
                std::lock_guard<std::mutex> lock(live_mutex_);
                live_[id] = std::move(live);
            }
            const std::string what = std::string(realtime ? "real-time" : "fast") + " run of the " + run.plant->id() +
                                     " (" + std::to_string(run.samples()) + " samples)";
            try {
                manager_->start(id, std::move(run));
            } catch (const std::exception& e) {
                // Out of memory or threads: the run never started; say so in the store too.
                {
                    std::lock_guard<std::mutex> lock(live_mutex_);
                    live_.erase(id);
                }
                rigs_.release(id, "not started", "");
                store_->set_status(id, "failed", std::string("the run could not be started: ") + e.what());
                log::error("lab", what + " could not be started: " + e.what(), {0, id});
                throw HttpError{503, std::string("the run could not be started (") + e.what() + "); try a shorter run",
                                "", "memory"};
            }
            log::info("lab", what + " started", {0, id});
            return json_response(201, {{"id", id}, {"status", "running"}, {"realtime", realtime}});
        }),
        true);
    router.add("GET", "/api/rigs", [this](const Request&, const Params&) {
        return json_response(200, {{"rigs", rigs_.list()}});
    });
    router.add("GET", "/api/rigs/{id}",
               [this](const Request&, const Params& p) { return json_response(200, rigs_.get(p.at("id"))); });
    // The reset is stored before it clears the latch: a store that cannot take it is a 503
    // (busy) or 507 (full) and the rig stays latched.
    router.add("POST", "/api/rigs/{id}/reset", store_guarded([this](const Request&, const Params& p) {
                   nlohmann::json j = rigs_.reset(p.at("id"));
                   log::info("lab", "rig " + p.at("id") + " reset by the user: its fault is cleared");
                   return json_response(200, j);
               }));
    // The health check says whether the store takes writes (a store opened read-only on a full
    // disk is still a live server: 200, "store": "read_only" with the reason).
    router.set_health_fields([this] {
        nlohmann::json j = {{"store", store_->read_only() ? "read_only" : "ok"}};
        if (store_->read_only()) j["store_reason"] = store_->read_only_reason();
        return j;
    });
    router.add("GET", "/api/store",
               store_guarded([this](const Request&, const Params&) { return json_response(200, store_json()); }));
    router.add(
        "GET", "/api/runs", store_guarded([this](const Request& req, const Params&) {
            const auto q = query_of(req.target);
            const auto limit = int_param(q, "limit", 50, 1, 1000), offset = int_param(q, "offset", 0, 0, 1LL << 40);
            const std::string plant = q.count("plant") ? q.at("plant") : "",
                              status = q.count("status") ? q.at("status") : "";
            if (!status.empty() && !db::is_valid_status(status))
                throw HttpError{400, "unknown status \"" + status + "\"", "status", "value"};
            const std::string verdict = q.count("verdict") ? q.at("verdict") : "";
            if (!verdict.empty() && verdict != "pass" && verdict != "fail" && verdict != "none")
                throw HttpError{400, "unknown verdict \"" + verdict + "\": pass, fail or none", "verdict", "value"};
            nlohmann::json runs = nlohmann::json::array();
            for (const auto& r : store_->list(limit, offset, plant, status, verdict)) {
                nlohmann::json j = row_json(r);
                j.erase("spec");  // the list stays light; GET /api/runs/{id} has it
                runs.push_back(std::move(j));
            }
            return json_response(200, {{"runs", runs},
                                       {"total", store_->count(plant, status, verdict)},
                                       {"limit", limit},
                                       {"offset", offset}});
        }));
    router.add("GET", "/api/runs/{id}", store_guarded([this](const Request&, const Params& p) {
                   const auto row = store_->get(run_id(p));
                   if (!row) throw HttpError{404, "no run " + p.at("id"), "id", "not_found"};
                   nlohmann::json j = row_json(*row);
                   // Since this server started: who watches the run, and what slow clients lost.
                   j["stream"] = {{"clients", server_.state().count(topic(row->id))},
                                  {"frames_dropped", server_.state().dropped(topic(row->id))}};
                   return json_response(200, j);
               }));
    router.add("PATCH", "/api/runs/{id}", store_guarded([this](const Request& req, const Params& p) {
                   const std::int64_t id = run_id(p);
                   const nlohmann::json body = parse_json_body(req.body, server_.config().max_json_depth);
                   if (!body.is_object())
                       throw HttpError{400, "expected a JSON object like {\"name\": \"...\"}", "body", "value"};
                   for (const auto& [key, value] : body.items())
                       if (key != "name")
                           throw HttpError{400, "unknown field \"" + key + "\" (only name can change)", key, "unknown"};
                   if (!body.contains("name") || !body["name"].is_string())
                       throw HttpError{400, "name must be a string", "name", "value"};
                   const std::string name = body["name"].get<std::string>();
                   check_name(name, server_.config().max_name_bytes);
                   if (!store_->rename(id, name)) throw HttpError{404, "no run " + p.at("id"), "id", "not_found"};
                   return json_response(200, row_json(*store_->get(id)));
               }));
    router.add("POST", "/api/runs/{id}/stop", store_guarded([this](const Request&, const Params& p) {
                   const std::int64_t id = run_id(p);
                   const auto row = get_run(id);
                   if (!row) throw HttpError{404, "no run " + p.at("id"), "id", "not_found"};
                   if (!manager_->stop(id)) {
                       if (manager_->running(id))
                           throw HttpError{409,
                                           "run " + p.at("id") +
                                               " has ended; its end waits to be stored (the database is "
                                               "busy or full) and is stored as soon as it can be",
                                           "id", "conflict"};
                       throw HttpError{409, "run " + p.at("id") + " is not running (status " + row->status + ")", "id",
                                       "conflict"};
                   }
                   return json_response(202, {{"id", id}, {"status", "stopping"}});
               }));
    router.add("DELETE", "/api/runs/{id}", store_guarded([this](const Request&, const Params& p) {
                   const std::int64_t id = run_id(p);
                   // Hidden at once; stopped (input to zero) when running; its samples go in the
                   // background, in bounded steps, and the disk is given back (StoreJanitor).
                   if (!store_->mark_deleting(id)) throw HttpError{404, "no run " + p.at("id"), "id", "not_found"};
                   const bool was_running = manager_->stop(id);
                   janitor_->purge(id);
                   log::info("lab",
                             std::string("run deleted") + (was_running ? " (it was running: stopped)" : "") +
                                 "; its samples are purged in the background",
                             {0, id});
                   return json_response(200, {{"id", id}, {"deleted", true}});
               }));
    router.add(
        "GET", "/api/runs/{id}/samples.csv", store_guarded([this](const Request&, const Params& p) {
            const std::int64_t id = run_id(p);
            // Checked here, before the streaming answer exists, so an unknown run is a plain JSON 404.
            const auto row = store_->get(id);
            if (!row) throw HttpError{404, "no run " + p.at("id"), "id", "not_found"};
            // Streamed from the database piece by piece (a 20 s run is ~3 MB of CSV): the header,
            // then rows from read_rows, formatted by the one CSV writer (core/runtime/csv_writer). The cursor is
            // shared by the copies of the stream function; the store outlives the server's sessions.
            struct Cursor {
                core::SampleLayout layout;
                std::int64_t next = 0;
                bool header_sent = false;
                std::vector<double> chunk;  // the stored chunk holding `next`, decoded once
                std::int64_t chunk_first = 0, chunk_rows = 0;
            };
            auto cursor = std::make_shared<Cursor>();
            try {
                // A run stored with its layout (v2 on) has its units: the header says them.
                std::vector<std::string> units;
                if (row->layout.is_array())
                    for (const auto& c : row->layout)
                        units.push_back(c.is_object() ? c.value("unit", std::string()) : std::string());
                cursor->layout = units.empty() ? core::SampleLayout::from_names(row->columns)
                                               : core::SampleLayout::from_names(row->columns, units);
            } catch (const std::invalid_argument& e) {
                throw HttpError{500, "run " + p.at("id") + " has stored columns this build cannot read: " + e.what(),
                                "id", "internal"};
            }
            // At most 64 KiB a piece (Response::stream's contract): a cell is at most 24 characters
            // and its comma; 13 columns give 201 rows a piece.
            const std::int64_t cols = std::max<std::int64_t>(1, static_cast<std::int64_t>(row->columns.size()));
            const std::int64_t rows_per_piece = std::clamp<std::int64_t>((64 * 1024) / (25 * cols), 16, 2000);
            db::RunStore* store = store_.get();
            Response r;
            r.content_type = "text/csv";
            r.headers.push_back({"Content-Disposition", "attachment; filename=\"run-" + std::to_string(id) + ".csv\""});
            r.stream = [store, id, cursor, rows_per_piece](std::string& out) {
                if (!cursor->header_sent) {
                    core::append_csv_header(out, cursor->layout);
                    cursor->header_sent = true;
                }
                Cursor& c = *cursor;
                const std::size_t w = c.layout.width();
                if (c.next >= c.chunk_first + c.chunk_rows) {
                    c.chunk_rows = 0;
                    const std::int64_t end = store->read_rows(
                        id, c.next, 1, [&](std::int64_t first, const double* d, std::int64_t rows, int cols) {
                            if (c.chunk_rows) return;
                            if (static_cast<std::size_t>(cols) != w)
                                throw std::runtime_error("run " + std::to_string(id) + " has a chunk of " +
                                                         std::to_string(cols) + " columns, its layout " +
                                                         std::to_string(w));
                            c.chunk.assign(d, d + rows * cols);
                            c.chunk_first = first;
                            c.chunk_rows = rows;
                        });
                    if (end < 0)
                        throw std::runtime_error("run " + std::to_string(id) + " was deleted during the export");
                }
                const std::int64_t avail = c.chunk_first + c.chunk_rows - c.next;
                if (avail <= 0) return false;
                const std::int64_t n = std::min(avail, rows_per_piece);
                core::append_csv_rows(out, c.layout,
                                      c.chunk.data() + static_cast<std::size_t>(c.next - c.chunk_first) * w, n);
                c.next += n;
                return true;
            };
            return r;
        }));
    router.add_websocket("/ws/runs/{id}", [this](const Request& req, const Params& p) {
        const std::int64_t id = run_id(p);
        const auto row = get_run(id);
        if (!row) throw HttpError{404, "no run " + p.at("id"), "id", "not_found"};
        const auto q = query_of(req.target);
        const std::string from = q.count("from") ? q.at("from") : "start";
        if (from != "start" && from != "now")
            throw HttpError{400, "from must be \"start\" or \"now\"", "from", "value"};
        WebSocketRoute route;
        route.topic = topic(id);
        if (from == "start")
            route.replay = [this, id](std::int64_t from_row) {
                ReplayPiece piece;
                piece.next = from_row;
                // Status first, rows second: a run that was over at this moment has all its
                // rows stored, so the read below gets them all before done goes out.
                const auto r = get_run(id);
                if (!r) {
                    piece.caught_up = true;
                    return piece;
                }
                const bool over = db::is_final_status(r->status);
                // One frame per piece, however the rows were chunked when stored.
                std::vector<double> buf;
                std::int64_t first = from_row, rows = 0;
                std::size_t cols = 0;
                const std::int64_t next = store_->read_rows(
                    id, from_row, kReplayRows, [&](std::int64_t f0, const double* d, std::int64_t n, int c) {
                        if (rows == 0) first = f0;
                        cols = static_cast<std::size_t>(c);
                        buf.insert(buf.end(), d, d + n * c);
                        rows += n;
                    });
                if (rows > 0) {
                    Frame f;
                    f.kind = Frame::Kind::samples;
                    f.first_index = first;
                    f.end_index = first + rows;
                    f.text = std::make_shared<const std::string>(samples_message(
                        r->layout.is_null() ? requests::layout_json(core::SampleLayout::from_names(r->columns))
                                            : r->layout,
                        r->columns, first, buf.data(), static_cast<std::size_t>(rows), cols));
                    piece.frames.push_back(std::move(f));
                }
                if (next >= 0) piece.next = next;
                piece.caught_up = next < 0 || next == from_row;
                if (piece.caught_up && over) piece.frames.push_back(done_frame(r->status, r->metrics, r->error));
                return piece;
            };
        else
            route.replay = [this, id](std::int64_t) {
                // from=now: nothing to replay, but a run that is already over says so.
                ReplayPiece piece;
                piece.caught_up = true;
                const auto r = get_run(id);
                if (r && db::is_final_status(r->status))
                    piece.frames.push_back(done_frame(r->status, r->metrics, r->error));
                return piece;
            };
        return route;
    });
}

}  // namespace fulcrum::server
