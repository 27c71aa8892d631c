// `fulcrum serve`'s stop (issue 19, point 2), against the real process: SIGTERM ends it within
// 5 s whatever runs, an identification job running then is stored `interrupted`, and a new
// server starts on the same database at once. Before issue 19 a job with slow model
// evaluations kept the process (and the database's lock) for minutes after "stopped".
#include <sqlite3.h>
#include <sys/wait.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <iomanip>
#include <memory>
#include <sstream>
#include <string>
#include <thread>

#include "support/raw_sqlite.hpp"
#include "support/serve_fixture.hpp"

namespace {
using namespace fulcrum::test;

// The bound the issue gives, from the signal to the exit (the server's own deadline is 4 s).
constexpr double kStopBoundS = 5.0;

// Sends SIGTERM and waits (at most 20 s) for the exit; the seconds it took, the status.
double terminate(ServeFixture& s, bool& exited, int& status) {
    const auto t0 = std::chrono::steady_clock::now();
    s.child->send_signal(SIGTERM);
    exited = s.child->wait_exit(std::chrono::seconds(20), status);
    return seconds_since(t0);
}

// 300 samples 0.1 s apart of a QUBE at rest, imported; fitted at max_step_s 1e-5 each model
// evaluation is 3 million RK4 substeps (seconds).
std::int64_t import_slow_run(ServeFixture& s) {
    std::ostringstream csv;
    csv << "time_ms,arm_deg,pend_rad,volts\n";
    for (int k = 0; k < 300; ++k) csv << k * 100 << ",0,3.141592653589793,0\n";
    const nlohmann::json body = {
        {"plant", "qube"},
        {"name", "rest"},
        {"file", "rest.csv"},
        {"csv", csv.str()},
        {"columns",
         {{"t", "time_ms"}, {"outputs", {{"arm", "arm_deg"}, {"pendulum", "pend_rad"}}}, {"input", "volts"}}},
        {"units", {{"time_ms", "ms"}, {"arm_deg", "deg"}}}};
    const Reply r = s.post("/api/runs/import", body);
    INFO(r.body);
    REQUIRE(r.status == 201);
    return r.json_body().at("id").get<std::int64_t>();
}

}  // namespace

TEST_CASE("SIGTERM during a slow identification: exit 0 within 5 s, the job interrupted, a new server at once",
          "[server][identify][shutdown][issue19]") {
    ServeFixture s;
    const std::int64_t run = import_slow_run(s);
    const Reply started =
        s.post("/api/identify", {{"plant", "qube"},
                                 {"data", {{{"run_id", run}}}},
                                 {"estimate", {{"b_r", {{"initial", 0.005}, {"min", 1e-5}, {"max", 0.1}}}}},
                                 {"options", {{"max_step_s", 1e-5}}}});
    INFO(started.body);
    REQUIRE(started.status == 202);
    const std::int64_t id = started.json_body().at("id");
    std::this_thread::sleep_for(std::chrono::milliseconds(500));  // inside a model evaluation
    REQUIRE(get(s.port, "/api/identify/" + std::to_string(id)).json_body().at("status") == "running");
    bool exited = false;
    int status = -1;
    const double took = terminate(s, exited, status);
    WARN("SIGTERM to exit: " << took << " s");
    INFO(s.log());
    REQUIRE(exited);
    CHECK(took < kStopBoundS);
    CHECK(WIFEXITED(status));
    CHECK(WEXITSTATUS(status) == 0);
    // The same database, at once: the lock went with the process.
    s.start();
    const nlohmann::json j = get(s.port, "/api/identify/" + std::to_string(id)).json_body();
    CHECK(j.at("status") == "interrupted");
    CHECK_THAT(j.value("error", ""), Catch::Contains("server stopped"));
    CHECK(j.at("result").at("parameters").contains("b_r"));  // the estimate so far
}

TEST_CASE("SIGTERM with the store held by another process: the process ends within 5 s, a new server starts",
          "[server][shutdown][store][issue19]") {
    ServeFixture s;
    const Reply created = s.post("/api/runs", seesaw_run(30, true));
    INFO(created.body);
    REQUIRE(created.status == 201);
    const std::int64_t id = created.json_body().at("id");
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    auto other = std::make_unique<fulcrum::test::RawSqlite>(s.db);
    other->exec("BEGIN IMMEDIATE");
    bool exited = false;
    int status = -1;
    const double took = terminate(s, exited, status);
    WARN("SIGTERM to exit with the store held: " << took << " s, status " << (exited ? WEXITSTATUS(status) : -1));
    other->try_exec("ROLLBACK");
    other.reset();
    INFO(s.log());
    REQUIRE(exited);
    CHECK(took < kStopBoundS);
    CHECK(WIFEXITED(status));  // an exit, not a signal's death
    s.start();
    const std::string st = s.run(id).value("status", "");
    CHECK((st == "stopped" || st == "interrupted"));
}
