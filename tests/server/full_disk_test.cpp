// The run store on a full disk (issue 19, point 4), against the real `fulcrum serve` process
// with its database on a 40 MB tmpfs of its own: the reserve on every write (imports too), a
// delete that proceeds at 100 % and gives the space back, a run whose end cannot be stored
// that still ends (and a SIGTERM that does not hang), a server started on a full disk that
// comes up read-only and recovers when space returns. Needs mount(2) (root, as in CI); skipped
// with a warning where it is not permitted.
#include <fcntl.h>
#include <sys/mount.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <sqlite3.h>

#include <catch2/catch.hpp>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "support/import_bodies.hpp"
#include "support/raw_sqlite.hpp"
#include "support/serve_fixture.hpp"
#include "support/tmpfs.hpp"

namespace {
using namespace fulcrum::test;
using Catch::Matchers::Contains;

// An import of `rows` rows of the Qube (4 columns, about 40 bytes a row): `rows` = 18,000
// is about 0.8 MB of body and 1.9 MB stored.
nlohmann::json qube_import(int rows, const std::string& name) { return logger_import(logger_csv(rows), name); }

std::int64_t total_runs(ServeFixture& s) { return get(s.port, "/api/runs").json_body().at("total"); }

// Polls fn() every 50 ms until it is true or timeout_s passes; its last value.
template <class F>
bool eventually(double timeout_s, F fn) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    for (;;) {
        if (fn()) return true;
        if (std::chrono::steady_clock::now() > until) return false;
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
}
}  // namespace

TEST_CASE("full disk: an import that would eat the reserve is a 507 naming the disk, and leaves no run",
          "[server][store][full_disk]") {
    Tmpfs fs(40);
    REQUIRE_TMPFS(fs);
    // The default reserve (64 MiB) is more than this disk has: runs are refused, and so must
    // imports be (they were stored until the disk was full).
    ServeFixture s({}, {}, 0, fs.db());
    const std::uint64_t free_before = fs.free_bytes();
    REQUIRE(free_before < (64ull << 20));
    CHECK(s.post("/api/runs", seesaw_run(1, false)).status == 507);
    const Reply imported = s.post("/api/runs/import", qube_import(18000, "sweep"));
    INFO(imported.body);
    CHECK(imported.status == 507);
    CHECK(imported.json_body().value("kind", "") == "storage");
    const std::string error = imported.json_body().value("error", "");
    CHECK_THAT(error, Contains("the disk holding " + fs.db()) && Contains("below the reserve of 64.0 MiB") &&
                          Contains("delete runs to free space"));
    CHECK(total_runs(s) == 0);  // nothing half-imported
    // It wrote no samples: the disk lost no more than the empty file's few pages.
    CHECK(fs.free_bytes() + (2u << 20) > free_before);
    CHECK(s.alive());
}

TEST_CASE("full disk: with disk_reserve_bytes=0 a disk filled by imports still takes a delete and gets its space back",
          "[server][store][full_disk]") {
    Tmpfs fs(40);
    REQUIRE_TMPFS(fs);
    ServeFixture s({"--limit", "disk_reserve_bytes=0"}, {}, 0, fs.db());
    // Imports until the store says full: a 507, each refused one leaving nothing behind.
    std::vector<std::int64_t> ids;
    Reply refused;
    for (int i = 0; i < 40; ++i) {
        const Reply r = s.post("/api/runs/import", qube_import(18000, "sweep " + std::to_string(i)));
        if (r.status != 201) {
            refused = r;
            break;
        }
        ids.push_back(r.json_body().at("id"));
    }
    INFO(refused.body);
    REQUIRE(refused.status == 507);
    REQUIRE(ids.size() >= 5);
    const std::uint64_t free_full = fs.free_bytes();
    INFO("free when full: " << free_full << " bytes, " << ids.size() << " imports stored");
    CHECK(total_runs(s) == static_cast<std::int64_t>(ids.size()));  // the refused one left no run
    // Now to the last byte (another program fills the disk too), and delete every run. (The
    // ballast a refused import's clean-up may have used is made again first, when it can be.)
    eventually(3, [&] { return get(s.port, "/api/store").json_body().value("ballast_held", false); });
    fs.fill();
    REQUIRE(fs.free_bytes() == 0);
    const auto t0 = std::chrono::steady_clock::now();
    for (const std::int64_t id : ids) {
        const Reply del = call(s.port, http::verb::delete_, "/api/runs/" + std::to_string(id));
        INFO(del.body);
        CHECK(del.status == 200);
    }
    const double delete_s = seconds_since(t0);
    CHECK(total_runs(s) == 0);
    // The purges, vacuum and checkpoint give the runs' pages back to the file system; the
    // test's own filler file is still there, so what comes back is the store's.
    const bool back =
        eventually(30, [&] { return fs.free_bytes() > 20'000'000 && std::filesystem::file_size(fs.db()) < 2'000'000; });
    const std::uint64_t db_bytes = std::filesystem::file_size(fs.db());
    INFO("deletes took " << delete_s << " s; free after: " << fs.free_bytes() << " bytes; database " << db_bytes
                         << " bytes");
    INFO(s.log());
    CHECK(back);
    CHECK(db_bytes < 2'000'000);
    fs.remove();
    // And the store takes data again.
    CHECK(eventually(10, [&] { return s.post("/api/runs/import", qube_import(2000, "after")).status == 201; }));
    CHECK(s.alive());
}

TEST_CASE("full disk: a run whose end cannot be stored ends within a bound, stop answers, SIGTERM does not hang",
          "[server][store][full_disk]") {
    Tmpfs fs(40);
    REQUIRE_TMPFS(fs);
    ServeFixture s({"--limit", "disk_reserve_bytes=0"}, {}, 0, fs.db());
    const Reply created = s.post("/api/runs", seesaw_run(60, true));
    REQUIRE(created.status == 201);
    const std::int64_t id = created.json_body().at("id");
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    // Nothing saves the run's end: no slack in the WAL, no ballast, no free byte.
    fs.take_everything(s.db);
    REQUIRE(fs.free_bytes() == 0);
    // Its samples fail (the run is stopped, input to zero), then, unless the WAL still has
    // room for it, its end: retried, then given up, the run shown interrupted with the
    // reason. Either way it does not stay running (it did, retrying every second, for ever).
    const auto t0 = std::chrono::steady_clock::now();
    nlohmann::json run;
    const bool ended = eventually(30, [&] {
        run = s.run(id);
        return run.value("status", "") != "running";
    });
    const double end_s = seconds_since(t0);
    INFO(run.dump());
    INFO(s.log());
    CHECK(ended);
    CHECK(end_s < 20);
    const std::string end = run.value("status", "");
    CHECK((end == "interrupted" || end == "failed"));
    CHECK_THAT(run.value("error", ""), Contains("the disk holding " + fs.db()));
    if (end == "interrupted") CHECK_THAT(run.value("error", ""), Contains("could not be stored"));
    WARN("the run's end on the full disk: " << end);
    const auto s0 = std::chrono::steady_clock::now();
    const Reply stop = call(s.port, http::verb::post, "/api/runs/" + std::to_string(id) + "/stop");
    CHECK(stop.status == 409);
    CHECK(seconds_since(s0) < 2);
    // Space returns: the run's real end is stored.
    fs.remove();
    CHECK(eventually(10, [&] { return s.run(id).value("status", "") == "failed"; }));
    // A second run, the disk taken again, then SIGTERM: shutdown gives up on its end.
    const Reply second = s.post("/api/runs", seesaw_run(60, true));
    REQUIRE(second.status == 201);
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    fs.take_everything(s.db);
    const auto k0 = std::chrono::steady_clock::now();
    s.child->send_signal(SIGTERM);
    int status = 0;
    const bool exited = s.child->wait_exit(std::chrono::seconds(20), status);
    const double stop_s = seconds_since(k0);
    INFO("SIGTERM to exit: " << stop_s << " s");
    CHECK(exited);
    CHECK(stop_s < 10);
    CHECK_THAT(s.log(), Contains("fulcrum serve: stopped"));
}

TEST_CASE("full disk: a server started on a full disk is read-only, says so, and recovers when space returns",
          "[server][store][full_disk]") {
    Tmpfs fs(40);
    REQUIRE_TMPFS(fs);
    const std::vector<std::string> args{"--limit", "disk_reserve_bytes=0"};
    std::int64_t id = 0;
    {
        ServeFixture s(args, {}, 0, fs.db());
        const Reply created = s.post("/api/runs", seesaw_run(30, true));
        REQUIRE(created.status == 201);
        id = created.json_body().at("id");
        std::this_thread::sleep_for(std::chrono::milliseconds(2500));
        s.child->send_signal(SIGKILL);
        int status = 0;
        REQUIRE(s.child->wait_exit(std::chrono::seconds(10), status));
    }
    // The disk fills while the server is down (and another program has the file open).
    const auto holder = fs.take_everything(fs.db());
    REQUIRE(fs.free_bytes() == 0);
    ServeFixture s(args, {}, 0, fs.db());  // throws when it does not start
    INFO(s.log());
    CHECK_THAT(s.log(), Contains("read-only"));
    const nlohmann::json store = get(s.port, "/api/store").json_body();
    INFO(store.dump());
    CHECK(store.value("store", "") == "read_only");
    CHECK_THAT(store.value("reason", ""), Contains("full"));
    // The health check stays 200 (the server is alive) and says so too.
    const Reply health = get(s.port, "/api/health");
    CHECK(health.status == 200);
    CHECK(health.json_body().value("store", "") == "read_only");
    CHECK_THAT(health.json_body().value("store_reason", ""), Contains("full"));
    // Reads work; writes are refused with a 507 that says why.
    CHECK(total_runs(s) == 1);
    CHECK(s.run(id).value("status", "") == "interrupted");
    const Reply refused = s.post("/api/runs", seesaw_run(1, false));
    CHECK(refused.status == 507);
    CHECK_THAT(refused.json_body().value("error", ""), Contains("read-only"));
    // Space returns (someone deletes a file): writable again without a restart, the run
    // marked interrupted in the file and scored from its samples.
    fs.remove();
    CHECK(eventually(10, [&] { return get(s.port, "/api/store").json_body().value("store", "") == "ok"; }));
    CHECK(get(s.port, "/api/health").json_body().value("store", "") == "ok");
    nlohmann::json run;
    CHECK(eventually(20, [&] {
        run = s.run(id);
        return run.value("status", "") == "interrupted" && run.at("metrics").is_object();
    }));
    INFO(run.dump());
    CHECK(run.at("samples").get<int>() > 1500);
    const Reply created = s.post("/api/runs", seesaw_run(1, false));
    CHECK(created.status == 201);
    CHECK(s.alive());
}
