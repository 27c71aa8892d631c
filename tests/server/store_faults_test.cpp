// The run store under faults, against the real `fulcrum serve` process and its SQLite file:
// another process holding the database, the file filling up, a big run deleted during a
// real-time run, a damaged chunk, a crash. Before issue 10 each lost rows, left a run
// `running` forever, stalled the server or hung a client.
#include <sqlite3.h>
#include <sys/stat.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <ctime>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "db/run_store.hpp"
#include "requests/run_request.hpp"
#include "support/raw_sqlite.hpp"
#include "support/serve_fixture.hpp"

namespace {
using namespace fulcrum::test;
using Catch::Matchers::Contains;

// A second connection to the server's file, from this (another) process.
std::uintmax_t file_bytes(const std::string& db) {
    std::uintmax_t total = 0;
    for (const char* suffix : {"", "-wal"}) {
        std::error_code ec;
        const auto n = std::filesystem::file_size(db + suffix, ec);
        if (!ec) total += n;
    }
    return total;
}

// "2026-12-17T17:20:01.234Z" -> seconds since the epoch.
double iso_seconds(const std::string& iso) {
    std::tm tm{};
    REQUIRE(strptime(iso.c_str(), "%Y-%m-%dT%H:%M:%S", &tm) != nullptr);
    const auto dot = iso.find('.');
    return static_cast<double>(timegm(&tm)) + (dot == std::string::npos ? 0.0 : std::stod("0" + iso.substr(dot, 4)));
}
}  // namespace

TEST_CASE("another process holding the database for 7 s costs a real-time run no row", "[server][store]") {
    ServeFixture s;
    const Reply created = s.post("/api/runs", seesaw_run(6, true));
    REQUIRE(created.status == 201);
    const std::int64_t id = created.json_body().at("id");
    std::this_thread::sleep_for(std::chrono::seconds(1));
    {
        RawSqlite other(s.db);
        other.exec("BEGIN EXCLUSIVE");
        // Far past the store's busy timeout: the writer is told "busy" many times over.
        const auto t0 = std::chrono::steady_clock::now();
        double slowest_read_s = 0;
        while (std::chrono::steady_clock::now() - t0 < std::chrono::seconds(7)) {
            const auto r0 = std::chrono::steady_clock::now();
            CHECK(get(s.port, "/api/runs/" + std::to_string(id)).status == 200);  // WAL: readers go on
            slowest_read_s = std::max(slowest_read_s, seconds_since(r0));
            std::this_thread::sleep_for(std::chrono::milliseconds(250));
        }
        CHECK(slowest_read_s < 1.0);  // never held for a writer's whole wait
        // Writes from the API while the file is held: a 503 to retry, not a 500.
        const Reply refused = s.post("/api/runs", seesaw_run(1, false));
        CHECK(refused.status == 503);
        CHECK(refused.json_body().at("kind") == "busy");
        other.exec("COMMIT");
    }
    const auto run = s.wait_final(id, 30);
    INFO(run.dump());
    CHECK(run.at("status") == "completed");
    CHECK(run.at("samples") == 6001);
    CHECK(run.at("metrics").at("balance_time_s").get<double>() == Approx(1.849).margin(0.01));
    INFO(s.log());
    CHECK_THAT(s.log(), Contains("the store is busy"));
    CHECK_THAT(s.log(), Contains("nothing was lost"));
}

TEST_CASE("a database that fills up mid-run ends the run failed, its stored samples kept and scored",
          "[server][store]") {
    ServeFixture s({"--limit", "max_db_bytes=20000000"});
    const Reply created = s.post("/api/runs", seesaw_run(8, true));
    REQUIRE(created.status == 201);
    const std::int64_t id = created.json_body().at("id");
    std::this_thread::sleep_for(std::chrono::milliseconds(2500));  // past t_b = 1.85 s
    {
        // Another writer takes the file past the server's 20 MB cap: its next page is refused
        // with SQLITE_FULL, as on a full disk.
        RawSqlite other(s.db);
        other.exec("CREATE TABLE ballast(b BLOB); INSERT INTO ballast VALUES(zeroblob(30000000))");
    }
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    nlohmann::json run;
    do {
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
        run = s.run(id);
    } while (run.at("status") == "running" && std::chrono::steady_clock::now() < until);
    INFO(run.dump());
    CHECK(run.at("status") == "failed");
    CHECK_THAT(run.value("error", ""), Contains("storing the samples failed"));
    const int kept = run.at("samples");
    CHECK(kept > 2000);
    CHECK(kept < 8001);
    // Scored from what is stored: balanced by then.
    REQUIRE(run.at("metrics").is_object());
    CHECK(run.at("metrics").at("balance_time_s").get<double>() == Approx(1.849).margin(0.01));
    CHECK(call(s.port, http::verb::post, "/api/runs/" + std::to_string(id) + "/stop").status == 409);
    // The CSV has exactly the stored rows.
    const Reply csv = get(s.port, "/api/runs/" + std::to_string(id) + "/samples.csv");
    CHECK(std::count(csv.body.begin(), csv.body.end(), '\n') == kept + 1);
    // A new run is refused up front now.
    CHECK(s.post("/api/runs", seesaw_run(1, false)).status == 507);
    CHECK(s.alive());
}

TEST_CASE("deleting a big run answers at once, never stalls a real-time run or the API, and gives the disk back",
          "[server][store]") {
    ServeFixture s;
    // 1,000 s of the seesaw at 1 kHz as a fast run: 1,000,001 rows, about 100 MB stored.
    const Reply big = s.post("/api/runs", seesaw_run(1000, false));
    REQUIRE(big.status == 201);
    const std::int64_t big_id = big.json_body().at("id");
    REQUIRE(s.wait_final(big_id, 120).at("samples") == 1000001);
    const std::uintmax_t before = file_bytes(s.db);
    REQUIRE(before > 80'000'000);

    const Reply rt = s.post("/api/runs", seesaw_run(5, true));
    REQUIRE(rt.status == 201);
    const std::int64_t rt_id = rt.json_body().at("id");
    std::this_thread::sleep_for(std::chrono::seconds(1));
    auto t0 = std::chrono::steady_clock::now();
    const Reply del = call(s.port, http::verb::delete_, "/api/runs/" + std::to_string(big_id));
    const double delete_s = seconds_since(t0);
    CHECK(del.status == 200);
    CHECK(get(s.port, "/api/runs/" + std::to_string(big_id)).status == 404);  // gone at once
    double worst_health_s = 0;
    for (int i = 0; i < 20; ++i) {
        t0 = std::chrono::steady_clock::now();
        CHECK(get(s.port, "/api/health").status == 200);
        worst_health_s = std::max(worst_health_s, seconds_since(t0));
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    const auto run = s.wait_final(rt_id, 30);
    INFO("DELETE took " << delete_s << " s, the slowest health check " << worst_health_s << " s; real-time run "
                        << run.at("timing").dump());
    CHECK(delete_s < 2.0);        // 12-35 s before
    CHECK(worst_health_s < 2.0);  // 21 s before
    CHECK(run.at("status") == "completed");
    CHECK(run.at("samples") == 5001);
    CHECK(run.at("timing").at("overruns").is_number());
    // The disk comes back once the purge is done.
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (file_bytes(s.db) > before / 4 && std::chrono::steady_clock::now() < until)
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    INFO("database + WAL: " << before << " bytes before, " << file_bytes(s.db) << " after");
    CHECK(file_bytes(s.db) < before / 4);
    CHECK_THAT(s.log(), Contains("deleted run purged"));
}

TEST_CASE("a replay that meets a damaged chunk ends with an error frame and close 1011", "[server][store]") {
    ServeFixture s;
    const Reply created = s.post("/api/runs", seesaw_run(2, false));
    REQUIRE(created.status == 201);
    const std::int64_t id = created.json_body().at("id");
    REQUIRE(s.wait_final(id).at("status") == "completed");
    {
        RawSqlite other(s.db);
        other.exec("UPDATE samples SET data = x'00112233' WHERE run_id = " + std::to_string(id));
    }
    WsClient ws;
    ws.connect(s.port, "/ws/runs/" + std::to_string(id));
    const nlohmann::json first = nlohmann::json::parse(ws.read());
    CHECK(first.at("type") == "error");
    CHECK_THAT(first.at("error").get<std::string>(), Contains("could not be read"));
    beast::error_code ec;
    ws.buffer.consume(ws.buffer.size());
    ws.ws.read(ws.buffer, ec);
    CHECK(ec == websocket::error::closed);
    CHECK(ws.ws.reason().code == websocket::close_code::internal_error);
    CHECK(s.alive());
}

TEST_CASE("after kill -9 the server listens before recovering, and an interrupted run keeps what is known",
          "[server][store]") {
    TempDir dir;
    const std::string db = dir.path + "/fulcrum.db";
    {
        ServeFixture s({}, {}, 0, db);
        const Reply created = s.post("/api/runs", seesaw_run(20, true));
        REQUIRE(created.status == 201);
        std::this_thread::sleep_for(std::chrono::milliseconds(2500));
        s.child->send_signal(SIGKILL);
        int status = 0;
        REQUIRE(s.child->wait_exit(std::chrono::seconds(10), status));
    }
    {
        // A second interrupted run, big: 1,000,000 rows written as a crashed server would have.
        fulcrum::db::RunStore store(db);
        const nlohmann::json spec = seesaw_run(1000, false);
        const auto prepared = fulcrum::requests::prepare_run(spec);
        const std::int64_t id =
            store.create_run("big", "seesaw", spec, fulcrum::requests::layout_json(prepared.layout));
        store.set_status(id, "running");
        const std::size_t w = prepared.layout.width();
        std::vector<double> rows(10000 * w, 0.0);
        for (std::int64_t k = 0; k < 1000000; k += 10000) {
            for (std::int64_t r = 0; r < 10000; ++r) rows[static_cast<std::size_t>(r) * w] = (k + r) * 1e-3;
            store.append_samples(id, k, rows.data(), 10000, static_cast<int>(w));
        }
    }
    std::this_thread::sleep_for(std::chrono::seconds(2));  // the restart is later than the crash
    ServeFixture s({}, {}, 0, db);
    const double restart = static_cast<double>(std::time(nullptr));
    const auto runs = get(s.port, "/api/runs").json_body().at("runs");  // answered while it recovers
    REQUIRE(runs.size() == 2);
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    nlohmann::json killed;
    while (std::chrono::steady_clock::now() < until) {
        killed = s.run(1);
        if (!killed.at("metrics").is_null() && !s.run(2).at("metrics").is_null()) break;
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    INFO(killed.dump());
    INFO(s.log());
    CHECK(killed.at("status") == "interrupted");
    const int kept = killed.at("samples");
    CHECK(kept > 1900);
    CHECK(killed.at("metrics").at("balance_time_s").get<double>() == Approx(1.849).margin(0.01));
    // Its end is its last sample, not the restart; its timing says what the samples cover.
    const double finished = iso_seconds(killed.at("finished")), started = iso_seconds(killed.at("started"));
    CHECK(finished - started == Approx((kept - 1) * 1e-3).margin(0.1));  // started: when the loop was handed over
    CHECK(finished < restart - 1.0);
    CHECK(killed.at("timing").at("interrupted") == true);
    CHECK(killed.at("timing").at("samples") == kept);
    CHECK(killed.at("timing").at("covered_s").get<double>() == Approx((kept - 1) * 1e-3).margin(1e-6));
    // The log says it listened before it recovered the big run.
    const std::string log = s.log();
    const auto listening = log.find("listening on");
    const auto recovered = log.find("metrics from its 1000000 stored samples");
    CHECK(listening != std::string::npos);
    CHECK(recovered != std::string::npos);
    CHECK(listening < recovered);
}

TEST_CASE("SIGTERM while another process holds the database stops within a bound, saying what was lost",
          "[server][store]") {
    ServeFixture s;
    const Reply created = s.post("/api/runs", seesaw_run(30, true));
    REQUIRE(created.status == 201);
    std::this_thread::sleep_for(std::chrono::seconds(1));
    RawSqlite other(s.db);
    other.exec("BEGIN EXCLUSIVE");  // held past the shutdown: the store can never write again
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    const auto t0 = std::chrono::steady_clock::now();
    const bool clean = s.stop();  // SIGTERM, and up to 20 s for the exit
    const double stop_s = seconds_since(t0);
    other.exec("COMMIT");
    INFO("SIGTERM to exit: " << stop_s << " s");
    INFO(s.log());
    CHECK(clean);
    CHECK(stop_s < 10);  // it waited for the store forever before
    CHECK_THAT(s.log(), Contains("lost the run's end"));
    CHECK_THAT(s.log(), Contains("were not stored"));
}
