// The lab server attacked as an outsider would, on loopback with the default settings: each
// case is one that took the server down, let another site drive it, or answered input with a
// 500 before issue 10 (or, from the network layer's points of issue 19, let a target without
// its slash past the token, grew without bound for a client that never read, or locked
// everyone out with slow headers). Every one runs against the real `fulcrum serve` process.
#include <sys/socket.h>
#include <sys/stat.h>

#include <atomic>
#include <catch2/catch.hpp>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "support/serve_fixture.hpp"

namespace {
using namespace fulcrum::test;
using Catch::Matchers::Contains;

std::string nested(std::size_t depth) { return std::string(depth, '[') + std::string(depth, ']'); }
}  // namespace

TEST_CASE("a body nested 100,000 deep is a 400 before anything walks it, running runs go on", "[server][attack]") {
    ServeFixture s;
    const Reply started = s.post("/api/runs", seesaw_run(3, true));
    REQUIRE(started.status == 201);
    const std::int64_t id = started.json_body().at("id");

    const std::string deep_run = R"({"plant": "seesaw", "description": )" + nested(100000) + "}";
    const Reply r1 = call(s.port, http::verb::post, "/api/runs", deep_run);
    CHECK(r1.status == 400);
    CHECK(r1.json_body().at("field") == "body");
    CHECK(r1.json_body().at("kind") == "too_deep");
    const std::string deep_pole = R"({"model": {"A": [[0]], "B": [[1]]}, "poles": [)" + nested(100000) + "]}";
    const Reply r2 = call(s.port, http::verb::post, "/api/design", deep_pole);
    CHECK(r2.status == 400);
    CHECK(r2.json_body().at("kind") == "too_deep");
    // 64 levels are still a request (refused for what it says, not for its depth).
    const Reply r3 = call(s.port, http::verb::post, "/api/design", R"({"poles": )" + nested(63) + "}");
    CHECK(r3.status == 400);
    CHECK(r3.json_body().at("kind") != "too_deep");

    REQUIRE(s.alive());
    const auto run = s.wait_final(id);
    CHECK(run.at("status") == "completed");
    CHECK(run.at("samples") == 3001);
}

TEST_CASE("cross-site requests cannot start, stop or delete runs (CSRF)", "[server][attack]") {
    ServeFixture s;
    const std::string spec = seesaw_run(2, false).dump();
    // What a page elsewhere can send without a preflight: a text/plain no-cors POST.
    const Reply plain = call(s.port, http::verb::post, "/api/runs", spec,
                             {{"Content-Type", "text/plain"}, {"Origin", "http://evil.example"}});
    CHECK(plain.status == 403);
    CHECK(plain.json_body().at("field") == "Origin");
    // The same without an Origin (a form or script that strips it): the type alone refuses it.
    const Reply plain_no_origin = call(s.port, http::verb::post, "/api/runs", spec, {{"Content-Type", "text/plain"}});
    CHECK(plain_no_origin.status == 415);
    CHECK(plain_no_origin.json_body().at("field") == "Content-Type");
    const Reply fetch_site = call(s.port, http::verb::post, "/api/runs", spec, {{"Sec-Fetch-Site", "cross-site"}});
    CHECK(fetch_site.status == 403);
    CHECK(get(s.port, "/api/runs").json_body().at("total") == 0);

    // The dashboard's own origin, and a command-line client (no Origin), may.
    const Reply own =
        call(s.port, http::verb::post, "/api/runs", seesaw_run(30, true).dump(),
             {{"Origin", "http://127.0.0.1:" + std::to_string(s.port)}, {"Sec-Fetch-Site", "same-origin"}});
    REQUIRE(own.status == 201);
    const std::string id = std::to_string(own.json_body().at("id").get<int>());
    // Stopping and deleting from another site (no body: only Origin can tell).
    const Reply stop =
        call(s.port, http::verb::post, "/api/runs/" + id + "/stop", "", {{"Origin", "http://evil.example"}});
    CHECK(stop.status == 403);
    const Reply del = call(s.port, http::verb::delete_, "/api/runs/" + id, "", {{"Origin", "null"}});
    CHECK(del.status == 403);
    // Neither refused request stopped nor deleted it: it is still queued or running.
    const std::string status = s.run(std::stoll(id)).at("status");
    CHECK((status == "queued" || status == "running"));
    CHECK(call(s.port, http::verb::post, "/api/runs/" + id + "/stop", "").status == 202);
    CHECK(s.wait_final(std::stoll(id)).at("status") == "stopped");
}

TEST_CASE("DNS rebinding: without a token only this server's loopback names are answered", "[server][attack]") {
    ServeFixture s;
    const Reply created = s.post("/api/runs", seesaw_run(1, false));
    REQUIRE(created.status == 201);
    const std::string port = std::to_string(s.port);
    for (const std::string& host :
         std::vector<std::string>{"attacker.example:" + port, "attacker.example", "127.0.0.1:1", "localhost"}) {
        INFO("Host: " << host);
        const Reply list = get(s.port, "/api/runs", {{"Host", host}});
        CHECK(list.status == 403);
        CHECK(list.json_body().at("field") == "Host");
        CHECK(call(s.port, http::verb::delete_, "/api/runs/1", "", {{"Host", host}}).status == 403);
        CHECK(get(s.port, "/", {{"Host", host}}).status == 403);
    }
    for (const std::string& host :
         std::vector<std::string>{"127.0.0.1:" + port, "localhost:" + port, "[::1]:" + port, "LOCALHOST:" + port})
        CHECK(get(s.port, "/api/runs", {{"Host", host}}).status == 200);
    CHECK(get(s.port, "/api/runs/1").status == 200);  // not deleted
}

TEST_CASE("the token may come from a file or the environment, never the process list, with it, Host is free",
          "[server][attack]") {
    TempDir d;
    const std::string secret = "s3cret-from-a-file";
    write_token_file(d.path, secret);
    for (int how = 0; how < 2; ++how) {
        INFO((how == 0 ? "--token-file" : "FULCRUM_TOKEN"));
        ServeFixture s(
            how == 0 ? std::vector<std::string>{"--token-file", d.path + "/token"} : std::vector<std::string>{},
            how == 1 ? std::vector<std::string>{"FULCRUM_TOKEN=" + secret} : std::vector<std::string>{});
        CHECK(get(s.port, "/api/runs").status == 401);
        CHECK(get(s.port, "/api/runs", {{"Authorization", "Bearer " + secret}}).status == 200);
        // A lab PC reached by its name: the token decides, not the Host.
        CHECK(
            get(s.port, "/api/runs", {{"Authorization", "Bearer " + secret}, {"Host", "labpc.example:8080"}}).status ==
            200);
        const std::string cmdline = slurp("/proc/" + std::to_string(s.child->pid()) + "/cmdline");
        CHECK(cmdline.find(secret) == std::string::npos);
    }
    Child bad({"serve", "--port", "0", "--db", d.path + "/x.db", "--token-file", d.path + "/nope"}, d.path, "bad");
    int status = 0;
    REQUIRE(bad.wait_exit(std::chrono::seconds(10), status));
    CHECK(WEXITSTATUS(status) == 2);
    CHECK_THAT(bad.out() + bad.err(), Contains("--token-file"));
}

TEST_CASE("a wrong JSON type anywhere in a run spec is a 400 naming the field, never a 500", "[server][attack]") {
    ServeFixture s;
    const nlohmann::json base = seesaw_run(1, false);
    struct Case {
        const char* json_pointer;
        nlohmann::json value;
        const char* field;
    };
    const std::vector<Case> cases = {
        {"/realtime", "yes", "realtime"},
        {"/model", 5, "model"},
        {"/sensors", nlohmann::json::array(), "sensors"},
        {"/controller", "lqr", "controller"},
        {"/sensors", {1}, "sensors"},  // an object is expected: the field is sensors (not "sensors.0")
        {"/controller/method", nullptr, "controller.method"},
        {"/estimator", "luenberger", "estimator"},
        {"/metrics", 5, "metrics"},
        {"/integrator", "dopri5", ""},  // with rtol 0 below
        {"/duration_s", "20", "duration_s"},
        {"/x0", {{1, 2}}, "x0"},
        {"/actuator/saturation_v", {6}, "actuator.saturation_v"},
    };
    for (const auto& c : cases) {
        nlohmann::json spec = base;
        spec[nlohmann::json::json_pointer(c.json_pointer)] = c.value;
        if (std::string(c.json_pointer) == "/integrator") spec["rtol"] = 0;
        const Reply r = s.post("/api/runs", spec);
        INFO(c.json_pointer << " = " << c.value.dump() << " -> " << r.status << " " << r.body);
        CHECK(r.status == 400);
        const std::string field = r.json_body().value("field", "");
        CHECK_FALSE(field.empty());
        if (*c.field) CHECK(field.rfind(c.field, 0) == 0);
        if (std::string(c.json_pointer) == "/integrator") CHECK(field == "rtol");
        CHECK(field.back() != '.');
    }
    // Metric options are checked at POST, not when an hour-long run ends.
    for (const auto& [key, value] : std::vector<std::pair<std::string, nlohmann::json>>{
             {"band", -1}, {"window_s", "ten"}, {"limits_deg", {1, 2, 3, 4, 5, 6}}, {"signal", "no_such_state"}}) {
        nlohmann::json spec = base;
        spec["metrics"] = {{key, value}};
        const Reply r = s.post("/api/runs", spec);
        INFO("metrics." << key << " -> " << r.body);
        CHECK(r.status == 400);
        CHECK_THAT(r.json_body().value("field", ""), Contains("metrics." + key));
    }
    nlohmann::json long_name = base;
    long_name["name"] = std::string(900 * 1024, 'n');
    const Reply named = s.post("/api/runs", long_name);
    CHECK(named.status == 400);
    CHECK(named.json_body().at("field") == "name");
    CHECK(get(s.port, "/api/runs").json_body().at("total") == 0);
    REQUIRE(s.alive());
}

TEST_CASE("runs past the limits are refused with the reason: samples, concurrency, real time, memory, disk",
          "[server][attack]") {
    SECTION("samples per run and the real-time period") {
        ServeFixture s;
        const Reply huge = s.post("/api/runs", seesaw_run(3600, false, 0.18e-3));  // 2e7 samples
        CHECK(huge.status == 400);
        CHECK(huge.json_body().at("field") == "duration_s");
        CHECK_THAT(huge.json_body().at("error").get<std::string>(), Contains("max_samples_per_run"));
        const Reply tiny_dt = s.post("/api/runs", seesaw_run(0.001, true, 1e-8));
        CHECK(tiny_dt.status == 400);
        CHECK(tiny_dt.json_body().at("field") == "dt_s");
    }
    SECTION("concurrent runs") {
        ServeFixture s({"--limit", "max_runs=2", "--limit", "max_realtime_runs=4"});
        const Reply a = s.post("/api/runs", seesaw_run(30, true));
        const Reply b = s.post("/api/runs", seesaw_run(30, true));
        REQUIRE(a.status == 201);
        REQUIRE(b.status == 201);
        const Reply c = s.post("/api/runs", seesaw_run(1, false));
        CHECK(c.status == 429);
        CHECK_THAT(c.json_body().at("error").get<std::string>(), Contains("max_runs"));
        for (const Reply* r : {&a, &b})
            call(s.port, http::verb::post, "/api/runs/" + std::to_string(r->json_body().at("id").get<int>()) + "/stop");
        for (const Reply* r : {&a, &b}) CHECK(s.wait_final(r->json_body().at("id")).at("status") == "stopped");
        CHECK(s.post("/api/runs", seesaw_run(1, false)).status == 201);  // the slots are free again
    }
    SECTION("real-time runs: one per core less one by default, here one") {
        ServeFixture s({"--limit", "max_realtime_runs=1"});
        const Reply a = s.post("/api/runs", seesaw_run(30, true));
        REQUIRE(a.status == 201);
        const Reply b = s.post("/api/runs", seesaw_run(30, true));
        CHECK(b.status == 429);
        CHECK(b.json_body().at("field") == "realtime");
        CHECK(s.post("/api/runs", seesaw_run(1, false)).status == 201);  // a fast run still may
        call(s.port, http::verb::post, "/api/runs/" + std::to_string(a.json_body().at("id").get<int>()) + "/stop");
    }
    SECTION("the recordings' memory and the disk") {
        ServeFixture s({"--limit", "max_recording_bytes=50000000", "--limit", "max_db_bytes=30000000"});
        // 600 s at 1 kHz: 600,001 rows x 13 columns x 8 bytes = 62 MB of recording.
        const Reply mem = s.post("/api/runs", seesaw_run(600, false));
        CHECK(mem.status == 503);
        CHECK_THAT(mem.json_body().at("error").get<std::string>(), Contains("max_recording_bytes"));
        // 300 s: 31 MB, under the memory budget, over the 30 MB database.
        const Reply disk = s.post("/api/runs", seesaw_run(300, false));
        CHECK(disk.status == 507);
        CHECK_THAT(disk.json_body().at("error").get<std::string>(), Contains("max_db_bytes"));
        ServeFixture reserve({"--limit", "disk_reserve_bytes=1000000000000000"});
        const Reply full = reserve.post("/api/runs", seesaw_run(1, false));
        CHECK(full.status == 507);
        CHECK_THAT(full.json_body().at("error").get<std::string>(), Contains("disk_reserve_bytes"));
    }
}

TEST_CASE("design of a model past max_states is refused at once, heavy work leaves the network threads free",
          "[server][attack]") {
    ServeFixture s;
    auto model = [](int n) {
        nlohmann::json A = nlohmann::json::array(), B = nlohmann::json::array();
        for (int i = 0; i < n; ++i) {
            nlohmann::json row = nlohmann::json::array();
            for (int j = 0; j < n; ++j) row.push_back(i + 1 == j ? 1.0 : (i == j ? -1.0 : 0.0));
            A.push_back(row);
            B.push_back({i == n - 1 ? 1.0 : 0.0});
        }
        nlohmann::json Q_diag = nlohmann::json::array();
        for (int i = 0; i < n; ++i) Q_diag.push_back(1.0);
        return nlohmann::json{{"model", {{"A", A}, {"B", B}}}, {"method", "lqr"}, {"Q_diag", Q_diag}, {"R", 1}};
    };
    const auto t0 = std::chrono::steady_clock::now();
    const Reply big = s.post("/api/design", model(300));
    CHECK(seconds_since(t0) < 2.0);  // 10.5 s before the cap
    CHECK(big.status == 400);
    CHECK(big.json_body().at("kind") == "too_large");
    CHECK_THAT(big.json_body().at("field").get<std::string>(), Contains("model"));
    // Designs at the cap, several at once, while health checks go on.
    std::vector<std::thread> clients;
    std::atomic<int> ok{0};
    for (int i = 0; i < 4; ++i)
        clients.emplace_back([&] {
            const Reply r = s.post("/api/design", model(50));
            if (r.status == 200) ++ok;
            else FAIL_CHECK(r.body);
        });
    for (int i = 0; i < 20; ++i) CHECK(get(s.port, "/api/health").status == 200);
    for (auto& c : clients) c.join();
    CHECK(ok == 4);
}

TEST_CASE("out of file descriptors the server backs off instead of spinning, and serves again after",
          "[server][attack]") {
    // 64 descriptors: the database, the log files and a few dozen connections (all from
    // 127.0.0.1, so its per-client share is lifted: the descriptors must run out first).
    ServeFixture s({"--limit", "max_connections_per_client=1000"}, {}, 64);
    std::vector<int> held;
    for (int i = 0; i < 100; ++i)
        if (const int fd = open_raw_connection(s.port); fd >= 0) held.push_back(fd);
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    const double cpu0 = proc_cpu_s(s.child->pid());
    std::this_thread::sleep_for(std::chrono::seconds(2));
    const double cpu = proc_cpu_s(s.child->pid()) - cpu0;
    INFO("server CPU over 2 s with connections waiting in the backlog: " << cpu << " s");
    CHECK(cpu < 0.4);  // it spun at 95 % (1.9 s) before
    for (const int fd : held) close(fd);
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // the idle sessions time out or see EOF
    bool healthy = false;
    for (int i = 0; i < 100 && !healthy; ++i) {
        try {
            healthy = get(s.port, "/api/health").status == 200;
        } catch (const std::exception&) {
        }
        if (!healthy) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    CHECK(healthy);
    CHECK(s.alive());
    CHECK_THAT(s.log(), Contains("accept failed"));
}

TEST_CASE("past max_connections a new connection gets a 503 and is closed, the others are served", "[server][attack]") {
    ServeFixture s({"--limit", "max_connections=20"});
    std::vector<int> held;
    for (int i = 0; i < 20; ++i) {
        const int fd = open_raw_connection(s.port);
        REQUIRE(fd >= 0);
        held.push_back(fd);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    const Reply refused = get(s.port, "/api/health");
    CHECK(refused.status == 503);
    CHECK(refused.json_body().at("kind") == "busy");
    for (const int fd : held) close(fd);
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    CHECK(get(s.port, "/api/health").status == 200);
}

TEST_CASE("a request-target without its leading slash is a 400, not a way past the token, CSRF and Host checks",
          "[server][attack]") {
    TempDir d;
    const std::string secret = "s3cret-of-the-lab";
    write_token_file(d.path, secret);
    ServeFixture s({"--token-file", d.path + "/token"});
    const std::map<std::string, std::string> auth{{"Authorization", "Bearer " + secret}};
    const Reply created = call(s.port, http::verb::post, "/api/runs", seesaw_run(1, false).dump(), auth);
    REQUIRE(created.status == 201);
    const std::string id = std::to_string(created.json_body().at("id").get<int>());
    REQUIRE(s.wait_final(std::stoll(id), 60, auth).at("status") == "completed");

    // Without the slash (each of these answered the API without the token before), with the
    // token or without: one parse reads the target, and this is not one the server answers.
    for (const bool with_token : {false, true}) {
        INFO((with_token ? "with the token" : "without the token"));
        const auto h = with_token ? auth : std::map<std::string, std::string>{};
        const Reply list = get(s.port, "api/runs", h);
        CHECK(list.status == 400);
        CHECK(list.json_body().at("field") == "target");
        CHECK(list.json_body().at("kind") == "target");
        CHECK(call(s.port, http::verb::post, "api/runs", seesaw_run(1, false).dump(), h).status == 400);
        CHECK(call(s.port, http::verb::delete_, "api/runs/" + id, "", h).status == 400);
        CHECK(call(s.port, http::verb::post, "api/rigs/serial-ttyACM0/reset", "", h).status == 400);
        CHECK(call(s.port, http::verb::get, "api/health", "", h).status == 400);
        CHECK(upgrade(s.port, "ws/runs/" + id, h).status == 400);
    }
    // Nothing was started or deleted.
    const Reply after = get(s.port, "/api/runs", auth);
    REQUIRE(after.status == 200);
    CHECK(after.json_body().at("total") == 1);

    // Forms that were refused already stay refused: not the API, and no such file.
    for (const char* target : {"//api/runs", "/./api/runs", "/%61pi/runs", "//api/health"}) {
        INFO(target);
        const Reply r = get(s.port, target);
        CHECK(r.status == 404);
        CHECK(r.body.find("\"total\"") == std::string::npos);
    }

    // The absolute form (a proxy's, which RFC 9112 says a server must accept) is its path,
    // under the same token check.
    const std::string here = "http://127.0.0.1:" + std::to_string(s.port);
    CHECK(get(s.port, here + "/api/runs").status == 401);
    const Reply absolute = get(s.port, here + "/api/runs?limit=5", auth);
    REQUIRE(absolute.status == 200);
    CHECK(absolute.json_body().at("total") == 1);
    CHECK(absolute.json_body().at("limit") == 5);  // the query came along
    CHECK(call(s.port, http::verb::delete_, here + "/api/runs/" + id, "", auth).status == 200);
    CHECK(get(s.port, "/api/runs/" + id, auth).status == 404);
    CHECK(get(s.port, "HTTP://127.0.0.1:" + std::to_string(s.port), auth).status != 400);  // "/": the page
    CHECK(get(s.port, "http:///api/runs", auth).status == 400);                            // no authority
    CHECK(get(s.port, "https://127.0.0.1/api/runs", auth).status == 400);

    // "*" is a target for OPTIONS only.
    const Reply options = call(s.port, http::verb::options, "*");
    CHECK(options.status == 204);
    CHECK_THAT(options.header("Allow"), Contains("GET") && Contains("POST") && Contains("DELETE"));
    CHECK(get(s.port, "*").status == 400);
    CHECK(call(s.port, http::verb::post, "*", "{}", auth).status == 400);
    REQUIRE(s.alive());
}

TEST_CASE("an absolute-form target's authority passes the Host rules: without a token only loopback names",
          "[server][attack]") {
    ServeFixture s;
    const std::string port = std::to_string(s.port);
    // The authority stands for the Host (RFC 9112, 3.2.2): a rebinding name there is refused
    // whatever the Host field says.
    const Reply foreign = get(s.port, "http://attacker.example:" + port + "/api/runs");
    CHECK(foreign.status == 403);
    CHECK(foreign.json_body().at("field") == "Host");
    CHECK(call(s.port, http::verb::post, "http://attacker.example:" + port + "/api/runs", seesaw_run(1, false).dump())
              .status == 403);
    CHECK(get(s.port, "http://127.0.0.1:1/api/runs").status == 403);
    const Reply own = get(s.port, "http://localhost:" + port + "/api/runs", {{"Host", "attacker.example"}});
    CHECK(own.status == 200);
    CHECK(own.json_body().at("total") == 0);
    // Absolute-form requests are checked like the others for CSRF and then answered.
    CHECK(call(s.port, http::verb::post, "http://127.0.0.1:" + port + "/api/runs", seesaw_run(1, false).dump(),
               {{"Origin", "http://evil.example"}})
              .status == 403);
    CHECK(
        call(s.port, http::verb::post, "http://127.0.0.1:" + port + "/api/runs", seesaw_run(1, false).dump()).status ==
        201);
    CHECK(get(s.port, "api/runs").status == 400);
    CHECK(get(s.port, "/api/runs").json_body().at("total") == 1);
}

TEST_CASE("fulcrum serve has no /ws/echo, a client flooding a run's stream and never reading leaves memory bounded",
          "[server][attack]") {
    ServeFixture s;
    // The echo grew the server from 14 to 325 MB in 3 s; it was a test route.
    CHECK(upgrade(s.port, "/ws/echo").status == 404);
    const Reply started = s.post("/api/runs", seesaw_run(30, true));
    REQUIRE(started.status == 201);
    const std::int64_t id = started.json_body().at("id");
    const long rss0 = proc_status_kib(s.child->pid(), "VmRSS");
    WsClient flood;
    flood.connect(s.port, "/ws/runs/" + std::to_string(id));
    const std::string frame(1000 * 1000, 'x');  // under the 1 MiB message limit
    int sent = 0;
    long peak = rss0;
    const auto t0 = std::chrono::steady_clock::now();
    try {
        for (; sent < 400 && seconds_since(t0) < 4; ++sent) {
            flood.write(frame);
            if (sent % 20 == 0) peak = std::max(peak, proc_status_kib(s.child->pid(), "VmRSS"));
        }
    } catch (const std::exception& e) {
        INFO("the server closed the flood: " << e.what());
    }
    peak = std::max(peak, proc_status_kib(s.child->pid(), "VmRSS"));
    std::printf("run stream flood: %d frames of 1 MB in %.1f s; server RSS %ld -> %ld MiB\n", sent, seconds_since(t0),
                rss0 / 1024, peak / 1024);
    INFO("sent " << sent << " frames of 1 MB in " << seconds_since(t0) << " s; server RSS " << rss0 / 1024 << " -> "
                 << peak / 1024 << " MiB");
    CHECK(sent > 20);
    CHECK(peak - rss0 < 64 * 1024);
    CHECK(get(s.port, "/api/health").status == 200);
    call(s.port, http::verb::post, "/api/runs/" + std::to_string(id) + "/stop");
    CHECK(s.wait_final(id).at("status") == "stopped");
}

TEST_CASE("slowloris: a client trickling headers is closed at the header deadline, and cannot lock another out",
          "[server][attack]") {
    ServeFixture s;
    SECTION("one slow header is dropped after header_timeout_s (5 s), not after the 30 s body timeout") {
        const int fd = open_raw_connection(s.port);
        REQUIRE(fd >= 0);
        const std::string head = "GET /api/health HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ";
        REQUIRE(send(fd, head.data(), head.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(head.size()));
        const auto t0 = std::chrono::steady_clock::now();
        bool closed = false;
        while (!closed && seconds_since(t0) < 15) {  // a byte every 500 ms, 30 at most
            std::this_thread::sleep_for(std::chrono::milliseconds(500));
            char c;
            const ssize_t n = recv(fd, &c, 1, MSG_DONTWAIT | MSG_PEEK);
            closed = n == 0 || (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK) ||
                     send(fd, "a", 1, MSG_NOSIGNAL | MSG_DONTWAIT) != 1;
        }
        const double took = seconds_since(t0);
        close(fd);
        std::printf("slow header: closed by the server after %.1f s\n", took);
        INFO("closed after " << took << " s");
        CHECK(closed);
        CHECK(took >= 4.0);
        CHECK(took < 12.0);
        CHECK_THAT(s.log(), Contains("header_timeout_s"));
    }
    SECTION("520 slow connections from one address, a health check from another answered within 1 s") {
        SlowHeaders attacker(s.port, 520);  // from 127.0.0.1, a byte every 500 ms on each
        std::atomic<bool> stop{false};
        std::atomic<std::size_t> most_open{0};
        std::thread attack([&] {
            for (int i = 0; i < 30 && !stop; ++i) {  // 15 s at most
                most_open = std::max<std::size_t>(most_open, attacker.step());
                for (int k = 0; k < 20 && !stop; ++k) std::this_thread::sleep_for(std::chrono::milliseconds(25));
            }
        });
        std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // the attacker holds what it can
        int ok = 0, slow = 0;
        double worst = 0;
        std::string last;
        for (int i = 0; i < 20; ++i) {  // 20 checks over about 5 s, each its own connection
            const auto t0 = std::chrono::steady_clock::now();
            try {
                const Reply r = call_from("127.0.0.2", s.port, http::verb::get, "/api/health");
                const double took = seconds_since(t0);
                worst = std::max(worst, took);
                if (r.status == 200) ++ok;
                else last = std::to_string(r.status) + " " + r.body;
                if (took >= 1.0) ++slow;
            } catch (const std::exception& e) {
                last = e.what();
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(250));
        }
        // The attacker's own address is at its share (tried a few times: its connections
        // all reach the header deadline together and are reopened a moment later).
        Reply own;
        for (int i = 0; i < 5 && own.status != 503; ++i) {
            own = get(s.port, "/api/health");
            std::this_thread::sleep_for(std::chrono::milliseconds(100));
        }
        stop = true;
        attack.join();
        std::printf(
            "slowloris: attacker held up to %zu connections, %zu closed or refused; health checks from "
            "127.0.0.2: %d/20 answered 200, worst %.3f s\n",
            most_open.load(), attacker.closed(), ok, worst);
        INFO("attacker held up to " << most_open.load() << " connections, " << attacker.closed()
                                    << " closed or refused; worst health check " << worst
                                    << " s; last failure: " << last);
        CHECK(ok == 20);
        CHECK(slow == 0);
        CHECK(own.status == 503);
        CHECK_THAT(own.body, Contains("max_connections_per_client"));
        CHECK_THAT(s.log(), Contains("max_connections_per_client"));
    }
    CHECK(s.alive());
}
