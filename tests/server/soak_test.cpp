// The soak of issue 10: for FULCRUM_SOAK_S seconds (60 by default; CI runs 30), mixed valid
// and malformed requests (issue 19: targets without their slash, foreign absolute-form
// targets), fast runs up to the limits, deletes of large runs, slow WebSocket clients, a
// WebSocket flood on a run's stream and slow headers from a second address (slowloris),
// and imports into a second server whose disk (a 40 MB tmpfs) they fill, deleted on its 507,
// while one 1 kHz real-time run is watched from start to end. The server
// must never exit, its memory must stay bounded, no input may get a 500, and every run must
// end in a final status with its samples. Registered on its own (RUN_SERIAL): it loads both
// cores. The figures it prints are in the README.
#include <atomic>
#include <catch2/catch.hpp>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <mutex>
#include <random>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "requests/run_request.hpp"
#include "support/import_bodies.hpp"
#include "support/serve_fixture.hpp"
#include "support/tmpfs.hpp"

namespace {
using namespace fulcrum::test;
using nlohmann::json;
using steady = std::chrono::steady_clock;

double soak_seconds() {
    const char* s = std::getenv("FULCRUM_SOAK_S");
    return s ? std::atof(s) : 60.0;
}

// A malformed request of one of a dozen kinds; the answer must be a 4xx other than 404.
struct Bad {
    http::verb verb;
    std::string target, body;
    std::map<std::string, std::string> headers;
    bool may_be_valid = false;  // a type swap can land on a valid value (realtime: true, seed: 5)
};

Bad malformed(std::mt19937& rng, unsigned short port) {
    const json base = seesaw_run(1, false);
    std::vector<std::string> paths = {
        "/realtime",   "/model", "/sensors", "/controller/method",     "/estimator",         "/metrics",
        "/duration_s", "/dt_s",  "/x0",      "/actuator/saturation_v", "/controller/Q_diag", "/controller",
        "/plant",      "/seed",  "/rtol"};
    const std::vector<json> values = {nullptr, true, 5, -1e308, "x", json::array(), {1}, json::object(), {{"a", 1}}};
    switch (rng() % 10) {
        case 0: {  // type confusion
            json spec = base;
            spec[json::json_pointer(paths[rng() % paths.size()])] = values[rng() % values.size()];
            return {http::verb::post, "/api/runs", spec.dump(), {}, true};
        }
        case 1: {  // deep nesting
            const std::size_t depth = 65 + rng() % 50000;
            return {http::verb::post,
                    rng() % 2 ? "/api/runs" : "/api/design",
                    "{\"description\": " + std::string(depth, '[') + std::string(depth, ']') + "}",
                    {}};
        }
        case 2:  // not JSON
            return {http::verb::post, "/api/runs", "{\"plant\": \"seesaw\", ", {}};
        case 3:  // CSRF
            return {http::verb::post, "/api/runs", base.dump(), {{"Content-Type", "text/plain"}}};
        case 4:  // rebinding
            return {http::verb::get, "/api/runs", "", {{"Host", "attacker.example:" + std::to_string(port)}}};
        case 5: {  // a huge name
            json spec = base;
            spec["name"] = std::string(201 + rng() % 100000, 'n');
            return {http::verb::post, "/api/runs", spec.dump(), {}};
        }
        case 6: {  // a model past max_states
            json A = json::array(), B = json::array();
            for (int i = 0; i < 60; ++i) {
                A.push_back(json::array());
                for (int j = 0; j < 60; ++j) A.back().push_back(i == j ? -1.0 : 0.0);
                B.push_back({1.0});
            }
            return {http::verb::post, "/api/design", json{{"model", {{"A", A}, {"B", B}}}, {"R", 1}}.dump(), {}};
        }
        case 8: {  // a target without its slash (answered past the token check before issue 19)
            const char* targets[] = {"api/runs", "api/runs/1", "ws/runs/1", "api/health"};
            const http::verb verbs[] = {http::verb::get, http::verb::delete_, http::verb::get, http::verb::post};
            const std::size_t k = rng() % 4;
            return {verbs[k], targets[k], verbs[k] == http::verb::post ? base.dump() : "", {}};
        }
        case 9:  // an absolute-form target naming another host: its authority is the Host
            return {http::verb::get, "http://attacker.example:" + std::to_string(port) + "/api/runs", "", {}};
        default: {  // a run the limits refuse
            json spec = rng() % 2 ? seesaw_run(3600, false, 1e-4) : seesaw_run(1, true, 1e-8);
            return {http::verb::post, "/api/runs", spec.dump(), {}};
        }
    }
}
}  // namespace

TEST_CASE("soak: mixed load for a minute, one 1 kHz run watched throughout", "[soak]") {
    const double duration = soak_seconds();
    ServeFixture s;
    const pid_t pid = s.child->pid();
    std::atomic<bool> stop{false};
    std::atomic<long> peak_rss_kib{0};
    std::atomic<int> five_hundreds{0}, bad_requests{0}, unexpected{0}, fast_runs{0}, refused_runs{0}, deletes{0},
        slow_clients{0}, floods{0}, imports{0}, imports_full{0}, full_deletes{0};
    std::atomic<std::size_t> slow_headers_closed{0};
    std::mutex ids_mutex;
    std::set<std::int64_t> kept_ids;
    std::vector<std::string> notes;
    auto note = [&](const std::string& n) {
        std::lock_guard<std::mutex> lock(ids_mutex);
        if (notes.size() < 20) notes.push_back(n);
    };

    // The watched real-time run, a little longer than the soak.
    const json rt_spec = seesaw_run(duration + 2, true);
    const Reply rt = s.post("/api/runs", rt_spec);
    REQUIRE(rt.status == 201);
    const std::int64_t rt_id = rt.json_body().at("id");
    const std::int64_t rt_rows = static_cast<std::int64_t>(std::floor((duration + 2) / 0.001 + 1e-9)) + 1;
    std::int64_t watched_rows = 0;
    bool watched_in_order = true, watched_done = false;
    std::thread watcher([&] {
        try {
            WsClient ws;
            ws.connect(s.port, "/ws/runs/" + std::to_string(rt_id));
            for (;;) {
                const json m = json::parse(ws.read());
                if (m.at("type") == "samples") {
                    if (m.at("first_index") != watched_rows) watched_in_order = false;
                    watched_rows += static_cast<std::int64_t>(m.at("t").size());
                } else if (m.at("type") == "done") {
                    watched_done = true;
                    break;
                }
            }
        } catch (const std::exception& e) {
            note(std::string("watcher: ") + e.what());
        }
    });

    std::vector<std::thread> load;
    // Memory, every 100 ms.
    load.emplace_back([&] {
        while (!stop) {
            peak_rss_kib = std::max<long>(peak_rss_kib, proc_status_kib(pid, "VmRSS"));
            std::this_thread::sleep_for(std::chrono::milliseconds(100));
        }
    });
    // Malformed requests, two clients.
    for (int c = 0; c < 2; ++c)
        load.emplace_back([&, c] {
            std::mt19937 rng(1234 + c);
            while (!stop) {
                const Bad b = malformed(rng, s.port);
                try {
                    const Reply r = call(s.port, b.verb, b.target, b.body, b.headers);
                    ++bad_requests;
                    if (r.status >= 500 && r.status != 503 && r.status != 507) {
                        ++five_hundreds;
                        note(b.target + " -> " + std::to_string(r.status) + " " + r.body.substr(0, 200));
                    } else if ((r.status < 400 && !b.may_be_valid) || r.status == 404) {
                        ++unexpected;
                        note(b.target + " " + b.body.substr(0, 80) + " -> " + std::to_string(r.status));
                    }
                } catch (const std::exception& e) {
                    note(std::string("malformed client: ") + e.what());
                    ++unexpected;
                }
            }
        });
    // Fast runs up to the limits (8 at once): 429 past them.
    load.emplace_back([&] {
        while (!stop) {
            const Reply r = s.post("/api/runs", seesaw_run(20, false));
            if (r.status == 201) {
                ++fast_runs;
                std::lock_guard<std::mutex> lock(ids_mutex);
                kept_ids.insert(r.json_body().at("id").get<std::int64_t>());
            } else if (r.status == 429 || r.status == 503) {
                ++refused_runs;
            } else {
                ++unexpected;
                note("fast run -> " + std::to_string(r.status) + " " + r.body);
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(50));
        }
    });
    // Large runs (300 s at 1 kHz: 300,001 rows, 31 MB), deleted once stored.
    load.emplace_back([&] {
        while (!stop) {
            const Reply r = s.post("/api/runs", seesaw_run(300, false));
            if (r.status != 201) {
                std::this_thread::sleep_for(std::chrono::milliseconds(200));
                continue;
            }
            const std::int64_t id = r.json_body().at("id");
            const json done = s.wait_final(id, 60);
            if (done.at("samples") != 300001) note("large run stored " + done.at("samples").dump() + " rows");
            if (call(s.port, http::verb::delete_, "/api/runs/" + std::to_string(id)).status == 200) ++deletes;
        }
    });
    // Slow clients: replay the real-time run, read a frame every 200 ms, leave after 3 s.
    load.emplace_back([&] {
        while (!stop) {
            try {
                WsClient ws;
                ws.connect(s.port, "/ws/runs/" + std::to_string(rt_id));
                ++slow_clients;
                const auto until = steady::now() + std::chrono::seconds(3);
                while (steady::now() < until && !stop) {
                    ws.read();
                    std::this_thread::sleep_for(std::chrono::milliseconds(200));
                }
            } catch (const std::exception& e) {
                note(std::string("slow client: ") + e.what());
            }
        }
    });

    // Slowloris from a second address (127.0.0.2): 100 connections trickling headers a byte
    // every 500 ms, reopened as the header deadline or the per-client cap closes them. The
    // clients above, on 127.0.0.1, must not notice.
    load.emplace_back([&] {
        SlowHeaders attacker(s.port, 100, "127.0.0.2");
        while (!stop) {
            attacker.step();
            for (int k = 0; k < 20 && !stop; ++k) std::this_thread::sleep_for(std::chrono::milliseconds(25));
        }
        slow_headers_closed = attacker.closed();
    });
    // A WebSocket flood on a real route: 512 KiB frames sent to the watched run's stream for
    // 2 s, nothing read, then the next client.
    load.emplace_back([&] {
        const std::string frame(512 * 1024, 'f');
        while (!stop) {
            try {
                WsClient ws;
                ws.connect(s.port, "/ws/runs/" + std::to_string(rt_id));
                ++floods;
                const auto until = steady::now() + std::chrono::seconds(2);
                for (int k = 0; k < 200 && steady::now() < until && !stop; ++k) ws.write(frame);
            } catch (const std::exception& e) {
                note(std::string("flood client: ") + e.what());
            }
        }
    });

    // Imports onto a full disk: a second server on a 40 MB tmpfs with no reserve, so that the
    // imports fill it to the last page; on its 507 the oldest import is deleted, which must
    // work at 100 % (the ballast) and give the space back. Every answer is a 201 or a
    // documented 503 / 507 / 429, never another 5xx.
    Tmpfs disk(40);
    std::unique_ptr<ServeFixture> full;
    if (disk.ok())
        full = std::make_unique<ServeFixture>(std::vector<std::string>{"--limit", "disk_reserve_bytes=0"},
                                              std::vector<std::string>{}, 0, disk.db());
    else WARN("no full-disk imports in this soak: " << disk.why);
    if (full)
        load.emplace_back([&] {
            std::vector<std::int64_t> stored;
            int k = 0;
            const nlohmann::json body = logger_import(logger_csv(18'000), "filler");
            while (!stop) {
                const Reply r = full->post("/api/runs/import", body);
                ++k;
                if (r.status == 201) {
                    ++imports;
                    stored.push_back(r.json_body().at("id").get<std::int64_t>());
                } else if (r.status == 507 && !stored.empty()) {
                    ++imports_full;
                    const std::int64_t oldest = stored.front();
                    stored.erase(stored.begin());
                    const Reply del = call(full->port, http::verb::delete_, "/api/runs/" + std::to_string(oldest));
                    if (del.status == 200) ++full_deletes;
                    else {
                        ++unexpected;
                        note("delete on a full disk -> " + std::to_string(del.status) + " " + del.body.substr(0, 200));
                    }
                } else if (r.status >= 500 && r.status != 503 && r.status != 507) {
                    ++five_hundreds;
                    note("import -> " + std::to_string(r.status) + " " + r.body.substr(0, 200));
                } else if (r.status != 503 && r.status != 507 && r.status != 429) {
                    ++unexpected;
                    note("import " + std::to_string(k) + " -> " + std::to_string(r.status) + " " +
                         r.body.substr(0, 200));
                }
            }
        });

    // The bare loop beside the server, in this process, under the same load: what the machine
    // allows a 1 kHz loop, to read the served run's figures against.
    json bare_timing;
    std::thread bare([&] {
        std::this_thread::sleep_for(std::chrono::duration<double>(duration / 3));
        try {
            bare_timing = fulcrum::requests::simulate(seesaw_run(std::min(10.0, duration / 3), true)).result["timing"];
        } catch (const std::exception& e) {
            note(std::string("bare loop: ") + e.what());
        }
    });

    const auto t0 = steady::now();
    bool alive_throughout = true;
    while (std::chrono::duration<double>(steady::now() - t0).count() < duration) {
        std::this_thread::sleep_for(std::chrono::milliseconds(250));
        alive_throughout = alive_throughout && s.alive();
    }
    stop = true;
    for (auto& t : load) t.join();
    watcher.join();
    bare.join();

    // Every run ends in a final status with its samples.
    const json rt_run = s.wait_final(rt_id, 60);
    std::int64_t not_final = 0, short_runs = 0;
    for (const std::int64_t id : kept_ids) {
        const json r = s.wait_final(id, 60);
        const std::string st = r.value("status", "");
        if (st != "completed") ++not_final;
        if (r.value("samples", 0) != 20001) ++short_runs;
    }
    const json timing = rt_run.at("timing");
    std::printf(
        "soak %.0f s: peak RSS %.0f MiB; %d malformed requests (%d 5xx, %d unexpected), %d fast runs "
        "(%d refused at the limits), %d large runs deleted, %d slow clients, %d WebSocket floods, %zu slow-header "
        "connections closed, %d imports onto a 40 MB disk (%d refused full, %d deleted at 100 %%); real-time run %s, "
        "%lld/%lld "
        "samples watched, overruns %s, lateness p99 %s us, max %s us\n",
        duration, peak_rss_kib / 1024.0, bad_requests.load(), five_hundreds.load(), unexpected.load(), fast_runs.load(),
        refused_runs.load(), deletes.load(), slow_clients.load(), floods.load(), slow_headers_closed.load(),
        imports.load(), imports_full.load(), full_deletes.load(), rt_run.value("status", "?").c_str(),
        static_cast<long long>(watched_rows), static_cast<long long>(rt_rows),
        timing.value("overruns", json()).dump().c_str(), timing.value("lateness_p99_us", json()).dump().c_str(),
        timing.value("lateness_max_us", json()).dump().c_str());
    std::printf(
        "bare 1 kHz loop beside it (this process, same load): %s samples, overruns %s, lateness p99 %s us, "
        "max %s us\n",
        bare_timing.value("samples", json()).dump().c_str(), bare_timing.value("overruns", json()).dump().c_str(),
        bare_timing.value("lateness_p99_us", json()).dump().c_str(),
        bare_timing.value("lateness_max_us", json()).dump().c_str());
    std::string all_notes;
    for (const auto& n : notes) all_notes += n + "\n";
    INFO(all_notes);
    INFO(s.log().substr(s.log().size() > 4000 ? s.log().size() - 4000 : 0));
    CHECK(alive_throughout);
    CHECK(s.alive());
    CHECK(five_hundreds == 0);
    CHECK(unexpected == 0);
    CHECK(bad_requests > 100);
    CHECK(fast_runs > 10);
    CHECK(deletes >= 1);
    CHECK(floods >= 1);
    CHECK(slow_headers_closed > 0);  // the header deadline (or the cap) closed them
    if (full) {
        INFO(full->log().substr(full->log().size() > 4000 ? full->log().size() - 4000 : 0));
        CHECK(full->alive());
        CHECK(imports_full > 0);              // the disk was full at least once ...
        CHECK(full_deletes == imports_full);  // ... and each delete on it worked
        CHECK(full->stop());
    }
    CHECK(not_final == 0);
    CHECK(short_runs == 0);
    CHECK(rt_run.at("status") == "completed");
    CHECK(rt_run.at("samples") == rt_rows);
    CHECK(watched_done);
    CHECK(watched_in_order);
    CHECK(watched_rows == rt_rows);
    CHECK(timing.at("overruns").is_number());
    // Bounded: the recordings' budget (1 GiB) is never near; the server's own share is small.
    CHECK(peak_rss_kib < 1536 * 1024);
    CHECK(s.stop());
}
