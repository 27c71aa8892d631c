#include "server/identify_jobs.hpp"

#include <chrono>

#include "core/identify/model_simulation.hpp"
#include "core/log/logger.hpp"
#include "db/sqlite/error.hpp"
#include "requests/design.hpp"
#include "requests/identify_request.hpp"
#include "requests/signal_request.hpp"
#include "server/route_params.hpp"
#include "server/shared_state.hpp"

namespace fulcrum::server {

namespace {

std::string job_topic(std::int64_t id) { return "identify:" + std::to_string(id); }

// How long a job's end is offered again to a store that does not take it, then how long once
// the server stops (its shutdown deadline is 4 s, cli/serve_command.cpp).
constexpr auto kStoreRetry = std::chrono::seconds(5);
constexpr auto kStoreRetryStopping = std::chrono::seconds(1);
// How long a stop waits for the jobs to end (each within a model substep and kStoreRetryStopping).
constexpr auto kStopWait = std::chrono::seconds(2);
// Ended jobs whose result the store never took, kept in memory for GET and the WebSocket.
constexpr std::size_t kMaxUnstored = 16;

Frame iteration_frame(const nlohmann::json& message, std::int64_t index) {
    Frame f;
    // Numbered like a run's rows, so the session's replay-then-live hand-over sends each
    // iteration once, in order (websocket_session).
    f.kind = Frame::Kind::samples;
    f.first_index = index;
    f.end_index = index + 1;
    f.text = std::make_shared<const std::string>(json_body(message));
    return f;
}

Frame job_done_frame(const std::string& status, const nlohmann::json& result, const std::string& error) {
    nlohmann::json done = {{"type", "done"}, {"status", status}};
    if (!result.is_null()) done["result"] = result;
    if (!error.empty()) done["error"] = error;
    Frame f;
    f.kind = Frame::Kind::done;
    f.text = std::make_shared<const std::string>(json_body(done));
    return f;
}

// {"run_id": N}: a stored run's samples as a table under its own column names (SI units).
// `budget` counts down the samples the job may still read (Config::max_identify_samples).
requests::DataSource stored_runs(db::RunStore& store, std::shared_ptr<std::int64_t> budget, std::int64_t limit) {
    return [&store, budget, limit](const nlohmann::json& entry, const std::string& field) {
        if (!entry.is_object())
            throw requests::RequestError(field, field + " must be {\"run_id\": N}, a stored run", "value");
        for (const auto& [key, value] : entry.items())
            if (key != "run_id" && key != "name")
                throw requests::RequestError(field + "." + key,
                                             "unknown field \"" + key + "\" in " + field + " (run_id, name)" +
                                                 (key == "csv" ? "; the server reads no files: import it "
                                                                 "first with POST /api/runs/import"
                                                               : ""),
                                             "value");
        if (!entry.contains("run_id"))
            throw requests::RequestError(field + ".run_id",
                                         field +
                                             " needs \"run_id\": a stored run (import a CSV file first: "
                                             "POST /api/runs/import)",
                                         "value");
        const nlohmann::json& id = entry["run_id"];
        if (!id.is_number_integer() || id.get<std::int64_t>() < 1)
            throw requests::RequestError(field + ".run_id", field + ".run_id must be a run's id (a whole number >= 1)",
                                         "value");
        const std::int64_t run = id.get<std::int64_t>();
        const auto row = store.get(run);
        if (!row) throw requests::RequestError(field + ".run_id", "no run " + std::to_string(run), "not_found");
        if (row->status == "running" || row->status == "queued")
            throw requests::RequestError(
                field + ".run_id",
                "run " + std::to_string(run) + " is still " + row->status + "; identify from it when it has ended",
                "value");
        if (row->sample_count > *budget)
            throw requests::RequestError(field + ".run_id",
                                         "run " + std::to_string(run) + " has " + std::to_string(row->sample_count) +
                                             " samples; one identification reads at most " + std::to_string(limit) +
                                             " from all its runs (limit max_identify_samples): choose shorter runs",
                                         "too_large");
        *budget -= row->sample_count;
        requests::DataTable d;
        d.stored = true;
        d.run_id = run;
        d.K = row->K;
        d.name = entry.contains("name") && entry["name"].is_string()
                     ? entry["name"].get<std::string>()
                     : "run " + std::to_string(run) + (row->name.empty() ? "" : " (" + row->name + ")");
        d.table.names = row->columns;
        d.table.columns.assign(row->columns.size(), {});
        for (auto& c : d.table.columns) c.reserve(static_cast<std::size_t>(row->sample_count));
        store.for_each_chunk(run, [&](std::int64_t, const double* data, std::int64_t rows, int cols) {
            for (std::int64_t r = 0; r < rows; ++r)
                for (int c = 0; c < cols && static_cast<std::size_t>(c) < d.table.columns.size(); ++c)
                    d.table.columns[static_cast<std::size_t>(c)].push_back(data[r * cols + c]);
        });
        // A run driven with controller.excitation: the signal again, from its spec (it is
        // deterministic), so a closed-loop fit adds it to the model's command as the run did.
        const nlohmann::json& spec = row->spec;
        if (spec.is_object() && spec.contains("controller") && spec["controller"].is_object() &&
            spec["controller"].contains("excitation") && !spec["controller"]["excitation"].is_null()) {
            const int tc = d.table.find("t");
            if (tc >= 0) {
                const core::Excitation e =
                    requests::signal_from_json(spec["controller"]["excitation"], field + ".run_id", {}, "prbs", false);
                std::vector<double> values;
                values.reserve(d.table.columns[static_cast<std::size_t>(tc)].size());
                for (double t : d.table.columns[static_cast<std::size_t>(tc)]) values.push_back(e.value(t));
                d.table.names.push_back("excitation");
                d.table.columns.push_back(std::move(values));
            }
        }
        return d;
    };
}

}  // namespace

struct PreparedJob {
    requests::PreparedIdentification prepared;
};

IdentifyJobs::IdentifyJobs(Server& server, db::RunStore& store) : server_(server), store_(store) {}

IdentifyJobs::~IdentifyJobs() {
    cancel_all();
    std::map<std::int64_t, std::shared_ptr<Job>> jobs;
    {
        std::lock_guard<std::mutex> lock(jobs_mutex_);
        jobs.swap(jobs_);
    }
    // Each ends within a model substep and a bounded store retry (kStoreRetryStopping).
    for (auto& [id, job] : jobs)
        if (job->thread.joinable()) job->thread.join();
    // An end the store never took: offered once more, else the next start marks it interrupted.
    for (auto& [id, job] : jobs) {
        if (job->stored) continue;
        try {
            store_.finish_identification(id, "failed", job->result, job->error);
            log::info("identify", "the job's end was stored at shutdown (failed: " + job->error + ")", {0, id});
        } catch (const std::exception& e) {
            log::error("identify",
                       std::string("the job's end is lost (") + e.what() + "); the next start marks it interrupted",
                       {0, id});
        }
    }
}

void IdentifyJobs::cancel_all() {
    std::vector<std::shared_ptr<Job>> jobs;
    {
        std::lock_guard<std::mutex> lock(jobs_mutex_);
        stopping_ = true;
        for (auto& [id, job] : jobs_) {
            job->stopping = true;
            job->cancel = true;
            jobs.push_back(job);
        }
    }
    // Not under the lock: GET and the WebSocket's replay look jobs up meanwhile.
    const auto until = std::chrono::steady_clock::now() + kStopWait;
    for (const auto& job : jobs) {
        while (!job->returned && std::chrono::steady_clock::now() < until)
            std::this_thread::sleep_for(std::chrono::milliseconds(5));
        if (!job->returned)
            log::warn("identify", "the job has not ended 2 s after the stop; the server stops without its done frame",
                      {0, job->id});
    }
}

std::size_t IdentifyJobs::running_jobs() const {
    std::size_t n = 0;
    for (const auto& [id, job] : jobs_) n += job->finished ? 0 : 1;
    return n;
}

std::shared_ptr<IdentifyJobs::Job> IdentifyJobs::find_job(std::int64_t id) {
    std::lock_guard<std::mutex> lock(jobs_mutex_);
    const auto it = jobs_.find(id);
    return it == jobs_.end() ? nullptr : it->second;
}

void IdentifyJobs::reap_finished() {
    std::size_t unstored = 0;
    for (auto it = jobs_.begin(); it != jobs_.end();) {
        Job& job = *it->second;
        if (job.finished && job.thread.joinable()) job.thread.join();  // it has returned: immediate
        if (job.finished && !job.stored) ++unstored;
        if (job.finished && job.stored) {
            it = jobs_.erase(it);
        } else {
            ++it;
        }
    }
    // The oldest unstored ends go first (ids grow): their rows say running until the next start.
    for (auto it = jobs_.begin(); unstored > kMaxUnstored && it != jobs_.end();) {
        if (it->second->finished && !it->second->stored) {
            log::warn("identify",
                      "the job's end, never stored, is dropped from memory (more than " + std::to_string(kMaxUnstored) +
                          " such): " + it->second->error,
                      {0, it->first});
            it = jobs_.erase(it);
            --unstored;
        } else {
            ++it;
        }
    }
}

nlohmann::json IdentifyJobs::row_json(const db::IdentificationRow& stored, bool with_result) {
    // A job whose end the store never took: its row says running; the end in memory is the truth.
    db::IdentificationRow r = stored;
    bool unstored = false;
    if (r.status == "running") {
        if (const std::shared_ptr<Job> job = find_job(r.id); job && job->finished) {
            std::lock_guard<std::mutex> lock(job->mutex);
            r.status = job->status;
            r.error = job->error;
            r.result = job->result;
            unstored = !job->stored;
        }
    }
    nlohmann::json j = {
        {"id", r.id},       {"created", r.created},
        {"name", r.name},   {"status", r.status},
        {"plant", r.plant}, {"runs", {{"estimation", r.estimation_runs}, {"validation", r.validation_runs}}}};
    if (r.finished) j["finished"] = *r.finished;
    if (!r.error.empty()) j["error"] = r.error;
    if (unstored) j["stored"] = false;
    if (with_result) {
        j["spec"] = r.spec;
        j["result"] = r.result;
    } else if (r.result.is_object()) {
        // The list's summary: what was found, not the fit series.
        nlohmann::json s;
        for (const char* k : {"parameters", "iterations", "converged", "identifiable"})
            if (r.result.contains(k)) s[k] = r.result[k];
        j["summary"] = s;
    }
    return j;
}

void IdentifyJobs::run(std::shared_ptr<Job> job, std::shared_ptr<PreparedJob> p) {
    const auto t0 = std::chrono::steady_clock::now();
    std::string status = "completed", error;
    nlohmann::json result;
    // Read before every model substep: a cancel stops the work within one.
    p->prepared.options.simulation.cancel = &job->cancel;
    try {
        result = requests::identify(p->prepared, [this, job](const core::GreyBoxIteration& it) {
            const nlohmann::json m = {{"type", "iteration"},
                                      {"iteration", it.iteration},
                                      {"cost", it.cost},
                                      {"gradient_norm", it.gradient_norm}};
            std::int64_t index;
            {
                std::lock_guard<std::mutex> lock(job->mutex);
                index = static_cast<std::int64_t>(job->iterations.size());
                job->iterations.push_back(m);
            }
            server_.state().send(job_topic(job->id), iteration_frame(m, index));
            return !job->cancel.load();
        });
        if (result.value("cancelled", false)) status = "cancelled";
    } catch (const core::SimulationCancelled&) {
        status = "cancelled";  // identify reports a cancel itself; this is a backstop
    } catch (const requests::RequestError& e) {
        // What only the fit can find (a set the data cannot identify, a model that diverges
        // from the guesses): the job fails with the field named.
        status = "failed";
        error = e.what();
        result = {{"field", e.field()}, {"kind", e.kind()}};
    } catch (const std::exception& e) {
        status = "failed";
        error = std::string("internal error (please report it): ") + e.what();
        log::error("identify", error, {0, job->id});
    }
    // A server that stops ends its jobs interrupted (the user did not cancel them), with the
    // estimate so far.
    if (status == "cancelled" && job->stopping) {
        status = "interrupted";
        error = "the server stopped during the identification; the estimate so far is kept";
    }
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (result.is_object() && status != "failed") result["wall_s"] = seconds;
    std::string why;
    const bool stored = store_end(*job, status, result, error, why);
    std::string shown_status = status, shown_error = error;
    if (!stored) {
        shown_status = "failed";
        shown_error = "the identification ended " + status + (error.empty() ? "" : " (" + error + ")") +
                      " but its result could not be stored (" + why +
                      "): this answer is its only copy, kept until the server stops";
    }
    log::info(
        "identify",
        "identification " + status + " in " + std::to_string(seconds) + " s" + (error.empty() ? "" : ": " + error),
        {0, job->id});
    {
        std::lock_guard<std::mutex> lock(job->mutex);
        job->status = shown_status;
        job->error = shown_error;
        job->result = result;
        job->stored = stored;
    }
    job->finished = true;
    server_.state().send(job_topic(job->id), job_done_frame(shown_status, result, shown_error));
    job->returned = true;
}

bool IdentifyJobs::store_end(Job& job, const std::string& status, const nlohmann::json& result,
                             const std::string& error, std::string& why) {
    const auto t0 = std::chrono::steady_clock::now();
    for (int attempt = 1;; ++attempt) {
        bool transient = false;
        try {
            store_.finish_identification(job.id, status, result, error);
            if (attempt > 1)
                log::info("identify", "the store took the job's end after " + std::to_string(attempt) + " tries",
                          {0, job.id});
            return true;
        } catch (const db::Error& e) {
            why = e.what();
            transient = e.transient();
        } catch (const std::exception& e) {
            why = e.what();
        }
        const auto window = job.stopping ? kStoreRetryStopping : kStoreRetry;
        const auto waited = std::chrono::steady_clock::now() - t0;
        if (waited >= window) {
            log::error("identify",
                       "the job's end (" + status + ") could not be stored after " + std::to_string(attempt) +
                           " tries: " + why + "; it is kept in memory until the server stops",
                       {0, job.id});
            return false;
        }
        if (attempt == 1)
            log::warn("identify",
                      "the job's end could not be stored (" + why + "); retrying" +
                          (transient ? " every 100 ms" : " every 500 ms"),
                      {0, job.id});
        std::this_thread::sleep_for(transient ? std::chrono::milliseconds(100) : std::chrono::milliseconds(500));
    }
}

void IdentifyJobs::add_routes() {
    Router& router = server_.router();
    router.add("POST", "/api/identify", store_guarded([this](const Request& req, const Params&) {
                   const nlohmann::json body = parse_json_body(req.body, server_.config().max_json_depth);
                   if (!body.is_object())
                       throw HttpError{400, "the identify spec must be a JSON object (docs/cli.md, \"identify\")",
                                       "body", "value"};
                   std::string name;
                   if (body.contains("name")) {
                       if (!body["name"].is_string()) throw HttpError{400, "name must be a string", "name", "value"};
                       name = body["name"].get<std::string>();
                       check_name(name, server_.config().max_name_bytes);
                   }
                   auto prepared = std::make_shared<PreparedJob>();
                   const std::int64_t limit = server_.config().max_identify_samples;
                   prepared->prepared = requests::prepare_identification(
                       body, stored_runs(store_, std::make_shared<std::int64_t>(limit), limit),
                       server_.config().max_substeps_per_sample);  // a 400 for any bad field
                   std::lock_guard<std::mutex> lock(jobs_mutex_);
                   if (stopping_)
                       throw HttpError{503, "the server is stopping: no new identification starts", "", "busy"};
                   reap_finished();
                   if (running_jobs() >= server_.config().max_identify_jobs)
                       throw HttpError{429,
                                       std::to_string(running_jobs()) +
                                           " identification(s) running, the most at once (limit "
                                           "max_identify_jobs): wait for it to end or cancel it",
                                       "", "busy"};
                   auto job = std::make_shared<Job>();
                   job->id = store_.create_identification(name, prepared->prepared.plant->id(), body,
                                                          prepared->prepared.estimation_runs,
                                                          prepared->prepared.validation_runs);
                   jobs_[job->id] = job;
                   job->thread = std::thread([this, job, prepared] { run(job, prepared); });
                   log::info("identify",
                             "identification of " + std::to_string(prepared->prepared.estimate.size()) + " " +
                                 prepared->prepared.plant->id() + " parameter(s) from " +
                                 std::to_string(prepared->prepared.data.size()) + " run(s) started",
                             {0, job->id});
                   return json_response(202, {{"id", job->id}, {"status", "running"}});
               }),
               true);
    router.add("GET", "/api/identify", store_guarded([this](const Request& req, const Params&) {
                   const auto q = query_of(req.target);
                   const auto limit = int_param(q, "limit", 50, 1, 1000),
                              offset = int_param(q, "offset", 0, 0, 1LL << 40);
                   nlohmann::json list = nlohmann::json::array();
                   for (const auto& r : store_.list_identifications(limit, offset)) list.push_back(row_json(r, false));
                   return json_response(200, {{"identifications", list},
                                              {"total", store_.count_identifications()},
                                              {"limit", limit},
                                              {"offset", offset}});
               }));
    router.add("GET", "/api/identify/{id}", store_guarded([this](const Request&, const Params& p) {
                   const std::int64_t id = id_param(p, "identification");
                   const auto row = store_.get_identification(id);
                   if (!row) throw HttpError{404, "no identification " + p.at("id"), "id", "not_found"};
                   nlohmann::json j = row_json(*row, true);
                   const std::shared_ptr<Job> job = find_job(id);
                   if (job && j.at("status") == "running") {
                       std::lock_guard<std::mutex> lock(job->mutex);
                       nlohmann::json cost = nlohmann::json::array();
                       for (const auto& m : job->iterations) cost.push_back(m["cost"]);
                       j["progress"] = {
                           {"iterations", job->iterations.size()}, {"cost", cost}, {"cancelling", job->cancel.load()}};
                   }
                   return json_response(200, j);
               }));
    router.add("POST", "/api/identify/{id}/cancel", store_guarded([this](const Request&, const Params& p) {
                   const std::int64_t id = id_param(p, "identification");
                   std::shared_ptr<Job> job;
                   {
                       std::lock_guard<std::mutex> lock(jobs_mutex_);
                       const auto it = jobs_.find(id);
                       if (it != jobs_.end() && !it->second->finished) {
                           it->second->cancel = true;
                           job = it->second;
                       }
                   }
                   if (!job) {
                       const auto row = store_.get_identification(id);
                       if (!row) throw HttpError{404, "no identification " + p.at("id"), "id", "not_found"};
                       throw HttpError{409,
                                       "identification " + p.at("id") + " is not running (status " +
                                           row_json(*row, false).at("status").get<std::string>() + ")",
                                       "id", "conflict"};
                   }
                   log::info("identify", "identification cancelled by the user: it ends within a model step", {0, id});
                   return json_response(202, {{"id", id}, {"status", "cancelling"}});
               }));
    router.add_websocket("/ws/identify/{id}", [this](const Request&, const Params& p) {
        const std::int64_t id = id_param(p, "identification");
        if (!store_.get_identification(id)) throw HttpError{404, "no identification " + p.at("id"), "id", "not_found"};
        WebSocketRoute route;
        route.topic = job_topic(id);
        route.replay = [this, id](std::int64_t from) {
            ReplayPiece piece;
            piece.next = from;
            // The row first: a job over at this moment has all its iterations in its result.
            const auto row = store_.get_identification(id);
            std::vector<nlohmann::json> its;
            const std::shared_ptr<Job> job = find_job(id);
            // Over in the store, or ended in memory (an end the store did not take, or one
            // being stored right now: its done frame is sent live too, and the session stops
            // at the first).
            const bool ended_in_memory = job && job->finished;
            const bool over = !row || row->status != "running" || ended_in_memory;
            if (job) {
                std::lock_guard<std::mutex> lock(job->mutex);
                its = job->iterations;
            } else if (row && row->result.is_object() && row->result.contains("cost")) {
                // An ended job the server no longer holds: its cost series, one message each.
                const auto& cost = row->result["cost"];
                for (std::size_t k = 0; k < cost.size(); ++k)
                    its.push_back({{"type", "iteration"}, {"iteration", k}, {"cost", cost[k]}});
            }
            for (std::int64_t k = from; k < static_cast<std::int64_t>(its.size()); ++k)
                piece.frames.push_back(iteration_frame(its[static_cast<std::size_t>(k)], k));
            piece.next = std::max<std::int64_t>(from, static_cast<std::int64_t>(its.size()));
            piece.caught_up = true;
            if (over && row && ended_in_memory && row->status == "running") {
                std::lock_guard<std::mutex> lock(job->mutex);
                piece.frames.push_back(job_done_frame(job->status, job->result, job->error));
            } else if (over && row) {
                piece.frames.push_back(job_done_frame(row->status, row->result, row->error));
            }
            return piece;
        };
        return route;
    });
}

}  // namespace fulcrum::server
