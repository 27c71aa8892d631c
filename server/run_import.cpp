#include "server/run_import.hpp"

#include "core/log/logger.hpp"
#include "requests/import_request.hpp"
#include "requests/run_request.hpp"
#include "server/route_params.hpp"

namespace fulcrum::server {

namespace {
// Rows per stored chunk: the size the run writer's batches have.
constexpr std::int64_t kImportChunkRows = 10000;
}  // namespace

void add_import_route(Router& router, db::RunStore& store, const Config& config) {
    router.add("POST", "/api/runs/import", [&store, &config](const Request& req, const Params&) {
        const nlohmann::json body = parse_json_body(req.body, config.max_json_depth);
        // Before the file is read (its text can be most of the body).
        if (body.is_object() && body.contains("name") && body["name"].is_string())
            check_name(body["name"].get<std::string>(), config.max_name_bytes);
        requests::PreparedImport run = requests::prepare_import(body, config.max_samples_per_run);  // a 400 for any bad field
        const std::int64_t id = store.create_run(run.name, run.plant->id(), run.spec, requests::layout_json(run.layout));
        const int cols = static_cast<int>(run.layout.width());
        try {
            store.set_status(id, "running");
            for (std::int64_t k = 0; k < run.row_count; k += kImportChunkRows) {
                const std::int64_t n = std::min(kImportChunkRows, run.row_count - k);
                store.append_samples(id, k, run.rows.data() + k * cols, n, cols);
            }
            store.set_result(id, nullptr, {{"source", "imported"}, {"samples", run.row_count}}, run.metrics);
            store.set_status(id, "completed");
        } catch (const db::Error& e) {
            // Nothing half-imported stays: the run and what was stored of it go.
            log::warn("lab", std::string("import refused by the store, the partial run removed: ") + e.what(), {0, id});
            try {
                store.remove(id);
            } catch (const db::Error& again) {
                log::error("lab", std::string("the partial import could not be removed either: ") + again.what(), {0, id});
            }
            if (e.transient())
                throw HttpError{503, std::string("the run store is busy; try again: ") + e.what(), "", "busy"};
            if (e.full()) throw HttpError{507, std::string("the run store is full: ") + e.what(), "", "storage"};
            throw;
        }
        log::info("lab", "run imported from " + run.spec.value("file", std::string("CSV")) + ": " + std::to_string(run.row_count) +
                             " samples of the " + run.plant->id(),
                  {0, id});
        return json_response(201, {{"id", id}, {"status", "completed"}, {"samples", run.row_count}, {"source", "imported"},
                                   {"metrics", run.metrics}});
    }, true);
}

}  // namespace fulcrum::server
