// A rig's fault latch across restarts of the real `fulcrum serve --rig PTY` process on one
// data dir (server/rig_registry.hpp, db/rig_latch_rows.cpp): the Arduino pendulum's firmware
// logic behind the pseudo-terminal (drivers/virtual, in this test process) trips the run, the
// server is stopped and started again on the same database, and the rig must still be latched.
#include <catch2/catch.hpp>
#include <chrono>
#include <memory>
#include <thread>

#include "drivers/virtual/virtual_device.hpp"
#include "server/rig_registry.hpp"
#include "support/raw_sqlite.hpp"
#include "support/seed_values.hpp"
#include "support/serve_fixture.hpp"
#include "support/tmpfs.hpp"

using namespace fulcrum::test;
using fulcrum::drivers::VirtualDevice;
using fulcrum::drivers::VirtualDeviceConfig;
using nlohmann::json;

namespace {
constexpr double kDeg = 3.14159265358979323846 / 180.0;

VirtualDeviceConfig tilted(double deg) {
    VirtualDeviceConfig c;
    c.x0 = Eigen::Vector4d(0, deg * kDeg, 0, 0);
    return c;
}

// No feedback (K = 0) from the device's tilt: the pendulum falls and the 10 deg envelope stops
// the run (or, on a loaded machine, the firmware's watchdog does first). Either way the run
// ends `failed` and the rig latches: what these tests need, whatever the reason.
json falling_run(const std::string& port) {
    return {{"plant", "furuta"},
            {"duration_s", 5},
            {"dt_s", 0.002},
            {"controller", {{"K", json::array({json::array({0, 0, 0, 0})})}}},
            {"rig", {{"driver", "serial"}, {"port", port}, {"envelope_deg", {{"pendulum", 10}}}}}};
}

// Seed 001's final K from a 2 deg tilt: the pendulum balances for the whole run (unless this
// machine holds the host off past the firmware's watchdog: the callers retry then).
json balancing_run(const std::string& port, double duration_s) {
    json K;
    for (const auto& l : seed_values()["furuta"]["lqr"])
        if (l["name"] == "final") K = l["K"];
    return {{"plant", "furuta"},
            {"duration_s", duration_s},
            {"dt_s", 0.002},
            {"controller", {{"K", K}, {"estimator", {{"type", "finite_difference"}}}}},
            {"rig", {{"driver", "serial"}, {"port", port}}}};
}

json rig_state(ServeFixture& s, const std::string& id) {
    const Reply r = get(s.port, "/api/rigs/" + id);
    INFO(r.body);
    REQUIRE(r.status == 200);
    return r.json_body();
}

// Polls GET /api/rigs/{id} until its state is `state` (or 10 s pass); the last answer.
json wait_rig(ServeFixture& s, const std::string& id, const std::string& state) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    json r = rig_state(s, id);
    while (r["state"] != state && std::chrono::steady_clock::now() < until) {
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
        r = rig_state(s, id);
    }
    return r;
}

std::size_t occurrences(const std::string& text, const std::string& what) {
    std::size_t n = 0;
    for (auto at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
    return n;
}

// A balancing run on the rig at `port`, then, half a second in, the disk taken to the last
// byte (Tmpfs::take_everything: no WAL slack, no ballast; `held_open` keeps its connection):
// the run's samples cannot be stored, so it is stopped and ends failed, and the rig's latch
// cannot be stored either. The run's id, or 0 when it had ended before the disk was taken (the
// firmware's watchdog, on a machine that held the host off: the caller tries again).
std::int64_t run_then_take_the_disk(ServeFixture& s, const Tmpfs& fs, const std::string& port,
                                    std::unique_ptr<RawSqlite>& held_open) {
    const Reply started = s.post("/api/runs", balancing_run(port, 30));
    REQUIRE(started.status == 201);
    const std::int64_t run = started.json_body()["id"];
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    if (rig_state(s, fulcrum::server::RigRegistry::id_of_port(port))["state"] != "running") return 0;
    held_open = fs.take_everything(s.db);
    REQUIRE(fs.free_bytes() == 0);
    return run;
}

void restart(ServeFixture& s, const std::vector<std::string>& args) {
    REQUIRE(s.stop());
    s.start(args);
}
}  // namespace

TEST_CASE("a rig's fault latch survives a server restart: same reason, run and count, refused until reset, idle after",
          "[server][rig][latch]") {
    VirtualDevice device(tilted(2.0));
    REQUIRE(device.start());
    VirtualDevice other(tilted(0.0));  // a second rig, never run
    REQUIRE(other.start());
    const std::string id = fulcrum::server::RigRegistry::id_of_port(device.path());
    const std::string other_id = fulcrum::server::RigRegistry::id_of_port(other.path());
    ServeFixture s({"--rig", device.path()});

    const Reply started = s.post("/api/runs", falling_run(device.path()));
    REQUIRE(started.status == 201);
    const std::int64_t run = started.json_body()["id"];
    const json done = s.wait_final(run, 30);
    REQUIRE(done["status"] == "failed");
    const json before = rig_state(s, id);
    REQUIRE(before["state"] == "fault");
    const std::string reason = before["fault"]["reason"];
    CHECK(reason == done["error"]);
    CHECK(before["fault"]["run_id"] == run);
    CHECK(before["fault"]["stored"] == true);
    CHECK(before["faults"] == 1);
    CHECK(before["runs"] == 1);
    CHECK(before["link"].is_object());

    SECTION("stopped and started again: still latched, a run refused, reset, idle after another restart") {
        restart(s, {"--rig", device.path()});
        const json after = rig_state(s, id);
        CHECK(after["state"] == "fault");
        CHECK(after["fault"]["reason"] == reason);
        CHECK(after["fault"]["at"] == before["fault"]["at"]);
        CHECK(after["fault"]["run_id"] == run);
        CHECK(after["fault"]["restored"] == true);
        CHECK(after["run_id"] == run);
        CHECK(after["faults"] == 1);
        CHECK(after["runs"] == 1);
        CHECK(after["link"].is_null());  // the tripped run's link figures are in its timing.link
        const json listed = get(s.port, "/api/rigs").json_body()["rigs"];
        REQUIRE(listed.size() == 1);
        CHECK(listed[0]["state"] == "fault");

        const Reply refused = s.post("/api/runs", falling_run(device.path()));
        CHECK(refused.status == 409);
        CHECK(refused.json_body()["kind"] == "fault");
        CHECK_THAT(refused.json_body()["error"].get<std::string>(),
                   Catch::Contains("latched in fault since run " + std::to_string(run)) && Catch::Contains(reason));

        {
            // Another process holds the database: the reset cannot be stored, so nothing is cleared.
            RawSqlite other(s.db);
            other.exec("BEGIN EXCLUSIVE");
            const Reply busy = call(s.port, http::verb::post, "/api/rigs/" + id + "/reset", "");
            INFO(busy.body);
            CHECK(busy.status == 503);
            CHECK(busy.json_body()["kind"] == "busy");
            CHECK(rig_state(s, id)["state"] == "fault");
            other.exec("ROLLBACK");
        }
        const Reply reset = call(s.port, http::verb::post, "/api/rigs/" + id + "/reset", "");
        REQUIRE(reset.status == 200);
        CHECK(reset.json_body()["state"] == "idle");

        restart(s, {"--rig", device.path()});
        const json cleared = rig_state(s, id);
        CHECK(cleared["state"] == "idle");
        CHECK_FALSE(cleared.contains("fault"));
        CHECK(cleared["run_id"].is_null());
        CHECK(cleared["faults"] == 1);  // a count of the rig's faults, kept by the reset
        CHECK(cleared["runs"] == 1);
    }
    SECTION("a latched rig left out of one start keeps its latch for the next") {
        restart(s, {"--rig", other.path()});
        const json listed = get(s.port, "/api/rigs").json_body()["rigs"];
        REQUIRE(listed.size() == 1);
        CHECK(listed[0]["id"] == other_id);
        CHECK(listed[0]["state"] == "idle");
        CHECK(listed[0]["faults"] == 0);
        CHECK(get(s.port, "/api/rigs/" + id).status == 404);
        // A reset of the rig that is not declared now touches nothing.
        CHECK(call(s.port, http::verb::post, "/api/rigs/" + id + "/reset", "").status == 404);

        restart(s, {"--rig", other.path(), "--rig", device.path()});
        const json back = rig_state(s, id);
        CHECK(back["state"] == "fault");
        CHECK(back["fault"]["reason"] == reason);
        CHECK(back["fault"]["run_id"] == run);
        CHECK(back["faults"] == 1);
        CHECK(rig_state(s, other_id)["state"] == "idle");
    }
}

TEST_CASE(
    "a latch the full disk cannot take is kept and shown unstored, a reset is a 507, and it is stored when space "
    "returns",
    "[server][rig][latch][full_disk]") {
    // The database on a 40 MiB tmpfs of the test's own, taken to the last byte mid-run.
    Tmpfs fs(40);
    REQUIRE_TMPFS(fs);
    constexpr int kAttempts = 4;
    for (int attempt = 1; attempt <= kAttempts; ++attempt) {
        VirtualDevice device(tilted(2.0));
        REQUIRE(device.start());
        const std::string id = fulcrum::server::RigRegistry::id_of_port(device.path());
        const std::string db = fs.path + "/attempt-" + std::to_string(attempt) + ".db";
        const std::vector<std::string> args{"--rig", device.path(), "--limit", "disk_reserve_bytes=0"};
        ServeFixture s(args, {}, 0, db);
        std::unique_ptr<RawSqlite> held_open;
        const std::int64_t run = run_then_take_the_disk(s, fs, device.path(), held_open);
        if (run == 0 && attempt < kAttempts) {
            WARN("attempt " << attempt << ": the run ended before the disk was filled: again");
            continue;
        }
        const json held = wait_rig(s, id, "fault");
        REQUIRE(held["state"] == "fault");
        INFO(held.dump());
        const std::string reason = held["fault"]["reason"];
        CHECK_THAT(reason, Catch::Contains("storing the samples failed"));
        CHECK(held["fault"]["stored"] == false);
        CHECK(held["fault"]["run_id"] == run);
        CHECK(held["faults"] == 1);
        // A reset the store cannot take clears nothing: 507, the rig still latched.
        const Reply reset = call(s.port, http::verb::post, "/api/rigs/" + id + "/reset", "");
        INFO(reset.body);
        CHECK(reset.status == 507);
        CHECK(reset.json_body()["kind"] == "storage");
        CHECK(rig_state(s, id)["state"] == "fault");
        CHECK(s.post("/api/runs", balancing_run(device.path(), 1)).status == 409);

        fs.remove();
        // The janitor stores it within about a second of the disk having room.
        const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
        json stored = rig_state(s, id);
        while (stored["fault"]["stored"] != true && std::chrono::steady_clock::now() < until) {
            std::this_thread::sleep_for(std::chrono::milliseconds(50));
            stored = rig_state(s, id);
        }
        CHECK(stored["fault"]["stored"] == true);
        CHECK(s.wait_final(run, 30)["status"] == "failed");
        // Said when it was not stored (once, though tried every second) and when it was.
        const std::string log = s.log();
        const std::string latch = "the fault latch of rig " + id + " (run " + std::to_string(run) + ": " + reason + ")";
        CHECK(occurrences(log, latch) == 2);
        CHECK(occurrences(log, latch + " could not be stored") == 1);
        CHECK(occurrences(log, latch + " is stored now") == 1);

        held_open.reset();
        restart(s, args);
        const json after = rig_state(s, id);
        CHECK(after["state"] == "fault");
        CHECK(after["fault"]["run_id"] == run);
        CHECK(after["fault"]["reason"] == reason);
        CHECK(after["faults"] == 1);
        break;
    }
}

TEST_CASE("a server stopped before the store took a rig's latch says so in its log",
          "[server][rig][latch][full_disk]") {
    Tmpfs fs(40);
    REQUIRE_TMPFS(fs);
    constexpr int kAttempts = 4;
    for (int attempt = 1; attempt <= kAttempts; ++attempt) {
        VirtualDevice device(tilted(2.0));
        REQUIRE(device.start());
        const std::string id = fulcrum::server::RigRegistry::id_of_port(device.path());
        ServeFixture s({"--rig", device.path(), "--limit", "disk_reserve_bytes=0"}, {}, 0,
                       fs.path + "/attempt-" + std::to_string(attempt) + ".db");
        std::unique_ptr<RawSqlite> held_open;
        const std::int64_t run = run_then_take_the_disk(s, fs, device.path(), held_open);
        if (run == 0 && attempt < kAttempts) {
            WARN("attempt " << attempt << ": the run ended before the disk was filled: again");
            continue;
        }
        const json held = wait_rig(s, id, "fault");
        REQUIRE(held["state"] == "fault");
        REQUIRE(held["fault"]["stored"] == false);
        CHECK(s.stop());  // SIGTERM on the full disk: the server still stops, within the fixture's 20 s
        CHECK_THAT(s.log(), Catch::Contains("1 rig state(s) could not be stored before the server stopped"));
        break;
    }
}

TEST_CASE("a server killed during a run on a rig comes back with the rig latched: no stop was confirmed",
          "[server][rig][latch]") {
    VirtualDevice device(tilted(2.0));
    REQUIRE(device.start());
    const std::string id = fulcrum::server::RigRegistry::id_of_port(device.path());
    ServeFixture s({"--rig", device.path()});
    std::int64_t run = 0;
    for (int attempt = 1; attempt <= 5 && run == 0; ++attempt) {
        const Reply started = s.post("/api/runs", balancing_run(device.path(), 30));
        REQUIRE(started.status == 201);
        const std::int64_t id_now = started.json_body()["id"];
        std::this_thread::sleep_for(std::chrono::milliseconds(300));
        if (rig_state(s, id)["state"] == "running") {
            run = id_now;
            break;
        }
        // The firmware's watchdog on a loaded machine ended it already: reset and try again.
        WARN("attempt " << attempt << ": the run had ended: " << s.run(id_now).value("error", ""));
        REQUIRE(call(s.port, http::verb::post, "/api/rigs/" + id + "/reset", "").status == 200);
    }
    REQUIRE(run > 0);
    const json before = rig_state(s, id);
    const std::int64_t faults = before["faults"];
    s.child->send_signal(SIGKILL);
    int status = 0;
    REQUIRE(s.child->wait_exit(std::chrono::seconds(10), status));

    s.start({"--rig", device.path()});
    const json after = rig_state(s, id);
    CHECK(after["state"] == "fault");
    CHECK(after["fault"]["run_id"] == run);
    CHECK(after["fault"]["restored"] == true);
    CHECK(after["faults"] == faults + 1);
    CHECK_THAT(after["fault"]["reason"].get<std::string>(),
               Catch::Matchers::Contains("run " + std::to_string(run) + " was running on this rig") &&
                   Catch::Matchers::Contains("no stop was confirmed"));
    // The run itself is marked interrupted by the store's own recovery.
    CHECK(s.wait_final(run, 20)["status"] == "interrupted");
    const Reply refused = s.post("/api/runs", balancing_run(device.path(), 1));
    CHECK(refused.status == 409);
    CHECK_THAT(refused.body, Catch::Matchers::Contains("no stop was confirmed"));
    // The latch is stored: another (clean) restart keeps it.
    restart(s, {"--rig", device.path()});
    CHECK(rig_state(s, id)["state"] == "fault");
}
