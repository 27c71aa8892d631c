#pragma once
// POST /api/runs/import: a measured run from CSV, stored like any run with
// "source": "imported" (requests/import_request.hpp has the body; docs/api.md the route).
// 201 {id, status: completed, samples, metrics}; a bad file is a 400 naming the line and the
// column. The route's body limit is max_import_bytes (an export of max_samples_per_run rows
// fits). Admitted as a run is: past max_samples_per_run rows a 400 as soon as the row is read;
// its rows held in memory count in max_recording_bytes with the runs in progress and the other
// imports (a 503 "memory" as soon as a chunk would pass it); samples the disk (less
// disk_reserve_bytes) or max_db_bytes cannot hold a 507 before anything is written. A store
// another process holds is tried again (kImportBusyTries) and then a 503 "busy"; a full one a
// 507; neither leaves a run behind.
#include <cstddef>
#include <functional>

#include "db/run_store.hpp"
#include "server/server.hpp"

namespace fulcrum::server {

// Tries of a store write while another process holds the database, 100 ms apart (each try
// waits RunStore::kBusyTimeoutMs itself): about 2.4 s, then the import is a 503.
inline constexpr int kImportBusyTries = 8;

// What an import is admitted against, from the Lab that owns the runs.
struct ImportAdmission {
    // Bytes the recordings of the runs in progress hold (RunManager::load().recording_bytes).
    std::function<std::size_t()> runs_recording_bytes;
    // Throws HttpError 507 when samples of `recording_bytes` (rows x columns x 8) would not fit
    // the disk (less disk_reserve_bytes) or max_db_bytes: a new run's check.
    std::function<void(std::size_t recording_bytes)> admit_storage;
};

void add_import_route(Router& router, db::RunStore& store, const Config& config, ImportAdmission admission);

}  // namespace fulcrum::server
