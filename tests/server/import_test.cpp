// POST /api/runs/import against the real `fulcrum serve` (issue 19, points 7, 8 and 9): a run
// the console exported imports again, up to max_samples_per_run rows; the server's peak memory
// is a small multiple of the file; the rows count in max_recording_bytes with the runs in
// progress; the disk reserve admits it; a store another process holds is a 503 busy with
// nothing half-imported; a value its unit makes infinite is a 400 naming the column and row.
#include <sqlite3.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "server/lab.hpp"
#include "server/server.hpp"
#include "support/import_bodies.hpp"
#include "support/raw_sqlite.hpp"
#include "support/serve_fixture.hpp"

namespace {
using namespace fulcrum::test;
using Catch::Matchers::Contains;

// VmHWM (the peak resident set) or VmRSS of a process, in bytes, from /proc/PID/status.
std::size_t proc_status_bytes(pid_t pid, const std::string& key) {
    std::ifstream in("/proc/" + std::to_string(pid) + "/status");
    std::string line;
    while (std::getline(in, line))
        if (line.rfind(key + ":", 0) == 0)
            return static_cast<std::size_t>(std::stoull(line.substr(key.size() + 1))) * 1024;
    FAIL("no " << key << " in /proc/" << pid << "/status");
    return 0;
}

std::int64_t runs_total(unsigned short port) { return get(port, "/api/runs").json_body().at("total"); }

std::vector<std::string> split_line(const std::string& line) {
    std::vector<std::string> cells;
    std::istringstream s(line);
    std::string c;
    while (std::getline(s, c, ',')) cells.push_back(c);
    return cells;
}

// The lines of a CSV text.
std::vector<std::string> csv_lines(const std::string& text) {
    std::vector<std::string> lines;
    std::istringstream in(text);
    std::string line;
    while (std::getline(in, line)) lines.push_back(line);
    return lines;
}

}  // namespace

TEST_CASE(
    "import: a run the console exported imports again, up to max_samples_per_run rows, and one row more is refused",
    "[server][import]") {
    // 20 s at 1 kHz: 20,001 rows, the cap; the export is about 4 MB (past the 1 MiB body_limit).
    ServeFixture s({"--limit", "max_samples_per_run=20001", "--limit", "body_limit=64000000"});
    const Reply created = s.post("/api/runs", seesaw_run(20, false));
    REQUIRE(created.status == 201);
    const std::int64_t id = created.json_body().at("id");
    REQUIRE(s.wait_final(id).at("status") == "completed");
    const Reply exported = get(s.port, "/api/runs/" + std::to_string(id) + "/samples.csv");
    REQUIRE(exported.status == 200);
    const auto original = csv_lines(exported.body);
    REQUIRE(original.size() == 20002);  // the header and 20,001 rows

    const Reply imported = s.post("/api/runs/import", {{"plant", "seesaw"}, {"name", "again"}, {"csv", exported.body}});
    INFO(imported.body.substr(0, 400));
    REQUIRE(imported.status == 201);
    CHECK(imported.json_body().at("samples") == 20001);
    const std::int64_t again = imported.json_body().at("id");
    const auto back = csv_lines(get(s.port, "/api/runs/" + std::to_string(again) + "/samples.csv").body);
    REQUIRE(back.size() == original.size());
    CHECK(back[0] == original[0]);  // the same layout, with its units
    // Time, the input and the measured channels as they were; the true states and the
    // estimates unknown (an import measures, nobody knows the rest).
    const auto names = split_line(original[0]);
    std::size_t mismatches = 0, unknown = 0;
    for (std::size_t k = 1; k < original.size(); ++k) {
        const auto a = split_line(original[k]), b = split_line(back[k]);
        REQUIRE(a.size() == names.size());
        REQUIRE(b.size() == names.size());
        for (std::size_t j = 0; j < names.size(); ++j) {
            const std::string& n = names[j];
            const bool kept = n == "t_s" || n == "u_V" || n.find("_meas_") != std::string::npos;
            if (kept && a[j] != b[j]) ++mismatches;
            if (!kept && n != "mode" && b[j] == "nan") ++unknown;
        }
    }
    CHECK(mismatches == 0);
    CHECK(unknown == 20001 * 8);  // 4 true states and 4 estimates a row

    // The imported run's own export ("nan" for what nobody knows) imports as well, the same.
    const Reply second_export = get(s.port, "/api/runs/" + std::to_string(again) + "/samples.csv");
    const Reply third = s.post("/api/runs/import", {{"plant", "seesaw"}, {"csv", second_export.body}});
    INFO(third.body.substr(0, 400));
    REQUIRE(third.status == 201);
    const Reply third_export =
        get(s.port, "/api/runs/" + std::to_string(third.json_body().at("id").get<std::int64_t>()) + "/samples.csv");
    CHECK(third_export.body == second_export.body);

    // One row past the cap: refused at that row, naming the limit; nothing stored.
    std::string over = exported.body;
    over += "20.001000" + original.back().substr(original.back().find(',')) + "\n";
    const Reply refused = s.post("/api/runs/import", {{"plant", "seesaw"}, {"csv", over}});
    CHECK(refused.status == 400);
    CHECK(refused.json_body().at("kind") == "too_large");
    CHECK_THAT(refused.json_body().at("error").get<std::string>(),
               Contains("max_samples_per_run") && Contains("line 20003"));
    CHECK(runs_total(s.port) == 3);
}

TEST_CASE(
    "import: the server's peak memory is a small multiple of the file, and a file past the row cap costs about its "
    "body",
    "[server][import][memory]") {
    const std::string csv = logger_csv(500'000);  // about 20 MB
    const nlohmann::json body = logger_import(csv);
    {
        ServeFixture s({"--limit", "body_limit=300000000", "--limit", "max_samples_per_run=4000000"});
        const std::size_t before = proc_status_bytes(s.child->pid(), "VmHWM");
        const Reply r = s.post("/api/runs/import", body);
        INFO(r.body.substr(0, 400));
        REQUIRE(r.status == 201);
        CHECK(r.json_body().at("samples") == 500'000);
        const std::size_t peak = proc_status_bytes(s.child->pid(), "VmHWM");
        const double ratio = static_cast<double>(peak - before) / static_cast<double>(csv.size());
        INFO("file " << csv.size() << " B, VmHWM " << before << " -> " << peak << " B: growth " << ratio
                     << " x the file");
        // The body (1x), its rows in the stored layout (13 doubles a row of ~40 bytes: 2.6x)
        // and the metrics' signals (0.8x); before issue 19 about 17x.
        CHECK(ratio < 6.0);
    }
    {
        // The cap passed at row 1,001: refused there, not after reading 500,000 rows.
        ServeFixture s({"--limit", "body_limit=300000000", "--limit", "max_samples_per_run=1000"});
        const std::size_t before = proc_status_bytes(s.child->pid(), "VmHWM");
        const Reply r = s.post("/api/runs/import", body);
        CHECK(r.status == 400);
        CHECK(r.json_body().at("kind") == "too_large");
        CHECK_THAT(r.json_body().at("error").get<std::string>(),
                   Contains("max_samples_per_run") && Contains("line 1002"));
        const std::size_t peak = proc_status_bytes(s.child->pid(), "VmHWM");
        const double ratio = static_cast<double>(peak - before) / static_cast<double>(csv.size());
        INFO("file " << csv.size() << " B, VmHWM " << before << " -> " << peak << " B: growth " << ratio
                     << " x the file");
        CHECK(ratio < 2.0);
        CHECK(runs_total(s.port) == 0);
    }
}

TEST_CASE("import: its rows count in max_recording_bytes with the runs in progress", "[server][import]") {
    // A real-time run of 100 s holds 100,001 rows x 13 x 8 = 10.4 MB; an import of 120,000
    // rows takes 12.5 MB more: past 20 MB together, under it alone.
    ServeFixture s({"--limit", "max_recording_bytes=20000000", "--limit", "body_limit=64000000"});
    const Reply run = s.post("/api/runs", seesaw_run(100, true));
    REQUIRE(run.status == 201);
    const std::int64_t id = run.json_body().at("id");
    const nlohmann::json body = logger_import(logger_csv(120'000));
    const Reply refused = s.post("/api/runs/import", body);
    CHECK(refused.status == 503);
    CHECK(refused.json_body().at("kind") == "memory");
    CHECK_THAT(refused.json_body().at("error").get<std::string>(), Contains("max_recording_bytes"));
    CHECK(runs_total(s.port) == 1);
    REQUIRE(call(s.port, http::verb::post, "/api/runs/" + std::to_string(id) + "/stop").status < 300);
    const std::string status = s.wait_final(id, 30).at("status");
    CHECK(status == "stopped");
    const Reply taken = s.post("/api/runs/import", body);
    INFO(taken.body.substr(0, 400));
    CHECK(taken.status == 201);
}

TEST_CASE("import: samples that would eat disk_reserve_bytes are a 507 before anything is written",
          "[server][import]") {
    ServeFixture s({"--limit", "disk_reserve_bytes=1000000000000000"});
    const Reply r = s.post("/api/runs/import", logger_import(logger_csv(100)));
    CHECK(r.status == 507);
    CHECK(r.json_body().at("kind") == "storage");
    CHECK_THAT(r.json_body().at("error").get<std::string>(), Contains("disk_reserve_bytes"));
    CHECK(runs_total(s.port) == 0);
}

TEST_CASE("import: while another process holds the database, tried again, then a 503 busy with nothing half-imported",
          "[server][import][store]") {
    ServeFixture s;
    const nlohmann::json body = logger_import(logger_csv(2'000));
    {
        RawSqlite other(s.db);
        REQUIRE(other.try_exec("BEGIN IMMEDIATE"));
        const auto t0 = std::chrono::steady_clock::now();
        const Reply r = s.post("/api/runs/import", body);
        const double took = seconds_since(t0);
        INFO(r.body);
        CHECK(r.status == 503);
        CHECK(r.json_body().at("kind") == "busy");
        CHECK(took > 1.0);   // tried again, not refused at the first busy answer
        CHECK(took < 10.0);  // a bounded number of times
        CHECK(runs_total(s.port) == 0);
        REQUIRE(other.try_exec("COMMIT"));
    }
    CHECK(runs_total(s.port) == 0);
    // A hold shorter than the tries: waited out.
    std::thread holder([&] {
        RawSqlite other(s.db);
        REQUIRE(other.try_exec("BEGIN IMMEDIATE"));
        std::this_thread::sleep_for(std::chrono::milliseconds(700));
        REQUIRE(other.try_exec("COMMIT"));
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    const Reply r = s.post("/api/runs/import", body);
    holder.join();
    INFO(r.body);
    CHECK(r.status == 201);
    CHECK(runs_total(s.port) == 1);
    CHECK_THAT(s.log(), Contains("busy for an import"));
}

TEST_CASE("import: a value its unit makes infinite is a 400 naming the column and the row",
          "[server][import][errors]") {
    ServeFixture s;
    std::string csv = "t,arm_rev,pend_rad,u\n";
    for (int k = 1; k <= 20; ++k) csv += std::to_string(k) + "," + (k == 12 ? "1e308" : "0.25") + ",0.1,0\n";
    const nlohmann::json body = {{"plant", "qube"},
                                 {"csv", csv},
                                 {"columns", {{"outputs", {{"arm", "arm_rev"}, {"pendulum", "pend_rad"}}}}},
                                 {"units", {{"arm_rev", "rev"}}}};
    const Reply r = s.post("/api/runs/import", body);
    INFO(r.body);
    CHECK(r.status == 400);
    CHECK(r.json_body().at("field") == "columns.outputs.arm");
    CHECK(r.json_body().at("kind") == "non_finite");
    CHECK_THAT(r.json_body().at("error").get<std::string>(),
               Contains("column 'arm_rev' row 12") && Contains("1e308 rev is not finite in rad"));
    CHECK(runs_total(s.port) == 0);
}

TEST_CASE("import: the route's body limit takes an export of max_samples_per_run rows", "[server][import]") {
    fulcrum::server::Config c;
    c.host = "127.0.0.1";
    c.port = 0;
    fulcrum::server::Server server(c);
    const auto dir = std::filesystem::temp_directory_path() / ("fulcrum-import-limit-" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    {
        fulcrum::server::Lab lab(server, (dir / "fulcrum.db").string());
        fulcrum::server::Request req;
        req.method = "POST";
        req.target = "/api/runs/import";
        // An exported row: 13 columns of at most 24 characters and a separator, its '\n'
        // escaped in JSON as two.
        const double export_bytes = static_cast<double>(c.max_samples_per_run) * (13 * 25 + 1);
        CHECK(static_cast<double>(server.router().body_limit(req, c.body_limit)) >= export_bytes);
        req.target = "/api/runs";
        CHECK(server.router().body_limit(req, c.body_limit) == c.body_limit);
    }
    std::filesystem::remove_all(dir);
}
