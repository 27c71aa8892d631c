#include "server/run_import.hpp"

#include <atomic>
#include <chrono>
#include <cstdio>
#include <memory>
#include <thread>

#include "core/log/logger.hpp"
#include "requests/import_request.hpp"
#include "requests/run_request.hpp"
#include "server/route_params.hpp"

namespace fulcrum::server {

namespace {

std::string import_mib(double bytes) {
    char b[32];
    std::snprintf(b, sizeof b, "%.1f MiB", bytes / (1024.0 * 1024.0));
    return b;
}

// One import's share of max_recording_bytes, given back when it goes: `held` is what all
// imports hold, checked with the runs' recordings before each addition.
class MemoryHold {
public:
    MemoryHold(std::atomic<std::size_t>& held, const ImportAdmission& admission, std::size_t max_bytes)
        : held_(held), admission_(admission), max_(max_bytes) {}
    ~MemoryHold() { held_.fetch_sub(bytes_); }
    MemoryHold(const MemoryHold&) = delete;
    MemoryHold& operator=(const MemoryHold&) = delete;

    // Takes `more` bytes, or throws HttpError 503 "memory" when the runs and imports would pass max_.
    void add(std::size_t more) {
        const std::size_t imports = held_.fetch_add(more) + more;
        const std::size_t runs = admission_.runs_recording_bytes ? admission_.runs_recording_bytes() : 0;
        if (runs + imports <= max_) {
            bytes_ += more;
            return;
        }
        held_.fetch_sub(more);
        throw HttpError{503,
                        "this import's rows need " + import_mib(static_cast<double>(bytes_ + more)) +
                            " so far and the runs and imports in progress hold " +
                            import_mib(static_cast<double>(runs + imports - bytes_ - more)) + " of the " +
                            import_mib(static_cast<double>(max_)) +
                            " allowed (limit max_recording_bytes); wait for a run to end or import a shorter file",
                        "csv", "memory"};
    }
    std::size_t bytes() const { return bytes_; }

private:
    std::atomic<std::size_t>& held_;
    const ImportAdmission& admission_;
    std::size_t max_;
    std::size_t bytes_ = 0;
};

// f() again after 100 ms while the store is busy (another process holds the file), as a run's
// rows are offered again, up to kImportBusyTries tries; then its db::Error goes out.
template <class F>
auto retry_busy(F&& f, std::int64_t id) {
    for (int attempt = 1;; ++attempt) {
        try {
            return f();
        } catch (const db::Error& e) {
            if (!e.transient() || attempt >= kImportBusyTries) throw;
            if (attempt == 1)
                log::warn("lab", std::string("the store is busy for an import; trying again: ") + e.what(), {0, id});
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
}

// Writes the run: its id. Nothing half-imported stays: on a store error the run goes again
// (tried as often) and the error becomes a 503 busy or a 507 full.
std::int64_t store_import(db::RunStore& store, const requests::PreparedImport& run) {
    std::int64_t id = -1;
    try {
        id = retry_busy(
            [&] { return store.create_run(run.name, run.plant->id(), run.spec, requests::layout_json(run.layout)); },
            0);
        retry_busy([&] { return store.set_status(id, "running"); }, id);
        const int cols = static_cast<int>(run.layout.width());
        std::int64_t first = 0;
        for (const auto& chunk : run.chunks) {
            const std::int64_t n = static_cast<std::int64_t>(chunk.size()) / cols;
            retry_busy([&] { return store.append_samples(id, first, chunk.data(), n, cols); }, id);
            first += n;
        }
        retry_busy(
            [&] {
                store.set_result(id, nullptr, {{"source", "imported"}, {"samples", run.row_count}}, run.metrics);
                return 0;
            },
            id);
        retry_busy([&] { return store.set_status(id, "completed"); }, id);
        return id;
    } catch (const db::Error& e) {
        if (id >= 0) {
            log::warn("lab", std::string("import refused by the store, the partial run removed: ") + e.what(), {0, id});
            try {
                retry_busy([&] { return store.remove(id); }, id);
            } catch (const db::Error& again) {
                log::error("lab", std::string("the partial import could not be removed either: ") + again.what(),
                           {0, id});
            }
        }
        if (e.transient())
            throw HttpError{
                503, std::string("the run store is busy (another process holds the database); try again: ") + e.what(),
                "", "busy"};
        if (e.full()) throw HttpError{507, std::string("the run store is full: ") + e.what(), "", "storage"};
        throw;
    }
}

}  // namespace

void add_import_route(Router& router, db::RunStore& store, const Config& config, ImportAdmission admission) {
    auto held = std::make_shared<std::atomic<std::size_t>>(0);
    router.add(
        "POST", "/api/runs/import",
        [&store, &config, held, admission](const Request& req, const Params&) {
            // The file's text stays in the body, read from there (no copy of it).
            const requests::ImportBody body = requests::parse_import_body(req.body, config.max_json_depth);
            // Before the file is read.
            if (body.request.is_object() && body.request.contains("name") && body.request["name"].is_string())
                check_name(body.request["name"].get<std::string>(), config.max_name_bytes);
            MemoryHold memory(*held, admission, config.max_recording_bytes);
            requests::ImportLimits limits{config.max_samples_per_run,
                                          [&memory](std::size_t more) { memory.add(more); }};
            const requests::PreparedImport run = requests::prepare_import(body, limits);  // a 400 for any bad field
            if (admission.admit_storage)
                admission.admit_storage(static_cast<std::size_t>(run.row_count) * run.layout.width() * sizeof(double));
            const std::int64_t id = store_import(store, run);
            log::info("lab",
                      "run imported from " + run.spec.value("file", std::string("CSV")) + ": " +
                          std::to_string(run.row_count) + " samples of the " + run.plant->id() + " (" +
                          import_mib(static_cast<double>(req.body.size())) + " of body, " +
                          import_mib(static_cast<double>(memory.bytes())) + " held)",
                      {0, id});
            return json_response(201, {{"id", id},
                                       {"status", "completed"},
                                       {"samples", run.row_count},
                                       {"source", "imported"},
                                       {"metrics", run.metrics}});
        },
        true);
    router.set_body_limit("POST", "/api/runs/import", config.max_import_bytes);
}

}  // namespace fulcrum::server
