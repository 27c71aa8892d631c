#pragma once
// POST /api/runs/import: a measured run from CSV, stored like any run with
// "source": "imported" (requests/import_request.hpp has the body; docs/api.md the route).
// 201 {id, status: completed, samples, metrics}; a bad file is a 400 naming the line and the
// column; a file the store cannot take is a 503 (busy) or 507 (full) and leaves no run behind.
#include "db/run_store.hpp"
#include "server/server.hpp"

namespace fulcrum::server {

void add_import_route(Router& router, db::RunStore& store, const Config& config);

}  // namespace fulcrum::server
