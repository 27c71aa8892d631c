// The runs API (server/lab) end to end: a real server with a real SQLite file, real clients.
#include <algorithm>
#include <catch2/catch.hpp>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <sys/wait.h>
#include <thread>

#include "core/log/logger.hpp"
#include "core/runtime/csv_writer.hpp"
#include "db/run_store.hpp"
#include "requests/run_request.hpp"
#include "server/lab.hpp"
#include "server/server.hpp"
#include "support/http_client.hpp"
#include "support/log_capture.hpp"
#include "support/seed_values.hpp"
#include "support/test_plant.hpp"

namespace {
using namespace fulcrum::test;
using fulcrum::server::Config;
using fulcrum::server::Server;
}  // namespace
namespace {
struct LabFixture {
    explicit LabFixture(std::size_t ws_queue_bytes = 1u << 20) : ws_queue_bytes(ws_queue_bytes) {
        base = fs::temp_directory_path() / ("fulcrum-lab-test-" + std::to_string(::getpid()));
        fs::remove_all(base);
        fs::create_directories(base);
        open();
    }
    void open() {
        Config c;
        c.host = "127.0.0.1";
        c.port = 0;
        c.ws_queue_bytes = ws_queue_bytes;
        server = std::make_unique<Server>(c);
        lab = std::make_unique<fulcrum::server::Lab>(*server, (base / "fulcrum.db").string());
        server->start();
        port = server->port();
    }
    void close() {
        lab->stop_all();
        server->stop();
        lab.reset();
        server.reset();
    }
    ~LabFixture() {
        if (server) close();
        std::error_code ec;
        fs::remove_all(base, ec);
    }
    json run_json(std::int64_t id) { return get(port, "/api/runs/" + std::to_string(id)).json_body(); }
    json wait_final(std::int64_t id, double timeout_s = 60) {
        const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
        for (;;) {
            json r = run_json(id);
            const std::string s = r.at("status");
            if ((s != "running" && s != "queued" && !r["metrics"].is_null()) ||
                std::chrono::steady_clock::now() > until)
                return r;
            std::this_thread::sleep_for(std::chrono::milliseconds(20));
        }
    }
    std::size_t ws_queue_bytes;
    fs::path base;
    std::unique_ptr<Server> server;
    std::unique_ptr<fulcrum::server::Lab> lab;
    unsigned short port = 0;
};

json lqr1_run(bool realtime, double duration = 20) {
    const auto& s = fulcrum::test::seed_values()["seesaw"];
    return {{"plant", "seesaw"},
            {"duration_s", duration},
            {"dt_s", 0.001},
            {"x0", s["initial_state"]},
            {"controller", {{"method", "lqr"}, {"Q_diag", {2000, 6000, 0, 0}}, {"R", 10}}},
            {"actuator", {{"saturation_v", 6}}},
            {"realtime", realtime},
            {"name", "LQR1 via the API"}};
}
}  // namespace

TEST_CASE("a seesaw LQR1 run through the API scores as fulcrum simulate, its CSV has 20,001 rows", "[server][lab]") {
    LabFixture f;
    const Reply created = call(f.port, http::verb::post, "/api/runs", lqr1_run(false).dump());
    INFO(created.body);
    REQUIRE(created.status == 201);
    const std::int64_t id = created.json_body().at("id");
    const json run = f.wait_final(id);
    REQUIRE(run.at("status") == "completed");
    CHECK(run.at("name") == "LQR1 via the API");
    CHECK(run.at("samples") == 20001);
    json spec = lqr1_run(false);
    spec.erase("realtime");
    spec.erase("name");
    const auto direct = fulcrum::requests::simulate(spec);
    CHECK(run.at("metrics") == direct.result.at("metrics"));
    const Reply csv = get(f.port, "/api/runs/" + std::to_string(id) + "/samples.csv");
    REQUIRE(csv.status == 200);
    CHECK_THAT(csv.header("Content-Disposition"), Catch::Matchers::Contains("attachment"));
    CHECK(std::count(csv.body.begin(), csv.body.end(), '\n') == 20002);  // header + 20,001 rows
    std::ostringstream expected;
    fulcrum::requests::write_csv(direct, expected);
    CHECK(csv.body == expected.str());
    // Listing, paging, filters.
    const json list = get(f.port, "/api/runs?plant=seesaw&limit=10").json_body();
    CHECK(list.at("total") == 1);
    CHECK(list.at("runs").at(0).at("id") == id);
    CHECK(get(f.port, "/api/runs?status=flying").status == 400);
    // A finished run cannot be stopped; unknown runs are 404.
    CHECK(call(f.port, http::verb::post, "/api/runs/" + std::to_string(id) + "/stop").status == 409);
    CHECK(get(f.port, "/api/runs/999").status == 404);
    CHECK(get(f.port, "/api/runs/abc").status == 404);
    CHECK(call(f.port, http::verb::delete_, "/api/runs/" + std::to_string(id)).status == 200);
    CHECK(get(f.port, "/api/runs/" + std::to_string(id)).status == 404);
}

TEST_CASE("the run list filters by the server's verdict: a balanced run passes, a seesaw that swings over fails",
          "[server][lab]") {
    LabFixture f;
    json good = lqr1_run(false, 12);
    json over = lqr1_run(false, 6);
    over["x0"] = {0.407, 0.212232037043, 0, 0};  // the cart at its end stop: t_b 0.25 s, then over level
    std::vector<std::int64_t> ids;
    for (const json& spec : {good, over}) {
        const Reply created = call(f.port, http::verb::post, "/api/runs", spec.dump());
        INFO(created.body);
        REQUIRE(created.status == 201);
        ids.push_back(created.json_body().at("id"));
        REQUIRE(f.wait_final(ids.back()).at("status") == "completed");  // both ran to their end
    }
    CHECK(f.run_json(ids[0]).at("metrics").at("verdict").at("result") == "pass");
    CHECK(f.run_json(ids[1]).at("metrics").at("verdict").at("result") == "fail");
    const json pass = get(f.port, "/api/runs?verdict=pass").json_body();
    REQUIRE(pass.at("total") == 1);
    CHECK(pass.at("runs").at(0).at("id") == ids[0]);
    const json fail = get(f.port, "/api/runs?verdict=fail&plant=seesaw").json_body();
    REQUIRE(fail.at("total") == 1);
    CHECK(fail.at("runs").at(0).at("id") == ids[1]);
    CHECK(get(f.port, "/api/runs?verdict=none").json_body().at("total") == 0);
    const Reply bad = get(f.port, "/api/runs?verdict=maybe");
    CHECK(bad.status == 400);
    CHECK(bad.json_body().at("field") == "verdict");
}

TEST_CASE("curl gets samples.csv streamed chunked (no Content-Length), equal to fulcrum simulate --csv",
          "[server][lab]") {
    if (std::system("which curl > /dev/null 2>&1") != 0) {
        WARN("curl not installed: chunked CSV download check skipped");
        return;
    }
    LabFixture f;
    const Reply created = call(f.port, http::verb::post, "/api/runs", lqr1_run(false).dump());
    REQUIRE(created.status == 201);
    const std::int64_t id = created.json_body().at("id");
    const json run = f.wait_final(id);
    REQUIRE(run.at("status") == "completed");
    REQUIRE(run.at("samples") == 20001);
    json spec = lqr1_run(false);
    spec.erase("realtime");
    spec.erase("name");
    std::ostringstream expected_out;
    fulcrum::requests::write_csv(fulcrum::requests::simulate(spec), expected_out);
    const std::string expected = expected_out.str();

    const auto slurp = [](const fs::path& p) {
        std::ifstream in(p, std::ios::binary);
        return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    };
    const auto lower = [](std::string t) {
        for (auto& c : t) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
        return t;
    };
    const std::string url = "http://127.0.0.1:" + std::to_string(f.port) + "/api/runs/";
    const fs::path header_file = f.base / "headers.txt", body_file = f.base / "body.csv";
    const auto curl = [&](const std::string& options, const std::string& target) {
        fs::remove(header_file);
        fs::remove(body_file);
        const std::string cmd = "curl -sS --max-time 30 " + options + " -D '" + header_file.string() + "' -o '" +
                                body_file.string() + "' '" + url + target + "'";
        INFO(cmd);
        REQUIRE(std::system(cmd.c_str()) == 0);
    };

    curl("", std::to_string(id) + "/samples.csv");
    const std::string headers = lower(slurp(header_file));
    INFO(headers);
    CHECK(headers.rfind("http/1.1 200", 0) == 0);
    CHECK_THAT(headers, Catch::Matchers::Contains("\r\ntransfer-encoding: chunked\r\n"));
    CHECK_THAT(headers, !Catch::Matchers::Contains("content-length"));
    CHECK_THAT(headers, Catch::Matchers::Contains("\r\ncontent-type: text/csv\r\n"));
    CHECK_THAT(headers, Catch::Matchers::Contains("content-disposition: attachment; filename=\"run-" +
                                                  std::to_string(id) + ".csv\""));
    const std::string body = slurp(body_file);
    CHECK(std::count(body.begin(), body.end(), '\n') == 20002);  // header + 20,001 rows
    CHECK(body == expected);

    // The raw chunked framing: several chunks, none over ~64 KiB, decoding to the same bytes.
    curl("--raw", std::to_string(id) + "/samples.csv");
    const std::string raw = slurp(body_file);
    std::string decoded;
    std::size_t at = 0, chunks = 0, largest = 0;
    bool last_seen = false;
    while (at < raw.size()) {
        const auto eol = raw.find("\r\n", at);
        REQUIRE(eol != std::string::npos);
        const std::size_t size = std::stoul(raw.substr(at, eol - at), nullptr, 16);
        at = eol + 2;
        if (size == 0) {
            last_seen = true;
            CHECK(raw.substr(at) == "\r\n");
            break;
        }
        REQUIRE(at + size + 2 <= raw.size());
        decoded.append(raw, at, size);
        CHECK(raw.substr(at + size, 2) == "\r\n");
        at += size + 2;
        ++chunks;
        largest = std::max(largest, size);
    }
    CHECK(last_seen);
    CHECK(decoded == expected);
    CHECK(chunks > 10);
    CHECK(largest <= 64u * 1024u);

    // HEAD: the header only (curl -I puts the header in the output file too, and nothing else).
    curl("-I", std::to_string(id) + "/samples.csv");
    const std::string head = lower(slurp(header_file));
    CHECK(head.rfind("http/1.1 200", 0) == 0);
    CHECK_THAT(head, Catch::Matchers::Contains("transfer-encoding: chunked"));
    CHECK(lower(slurp(body_file)) == head);

    // HTTP/1.0 has no chunked encoding: the body ends with the connection.
    curl("-0", std::to_string(id) + "/samples.csv");
    const std::string h10 = lower(slurp(header_file));
    CHECK(h10.rfind("http/1.0 200", 0) == 0);
    CHECK_THAT(h10, !Catch::Matchers::Contains("transfer-encoding"));
    CHECK(slurp(body_file) == expected);

    // An unknown run is a normal JSON 404, not a stream.
    const std::string cmd404 = "curl -sS --max-time 10 -D '" + header_file.string() + "' -o '" + body_file.string() +
                               "' '" + url + "999/samples.csv'";
    REQUIRE(std::system(cmd404.c_str()) == 0);
    const std::string h404 = lower(slurp(header_file));
    CHECK(h404.rfind("http/1.1 404", 0) == 0);
    CHECK_THAT(h404, Catch::Matchers::Contains("content-type: application/json"));
    CHECK_THAT(h404, Catch::Matchers::Contains("content-length"));
    CHECK_THAT(h404, !Catch::Matchers::Contains("transfer-encoding"));
    const json err = json::parse(slurp(body_file));
    CHECK(err.at("field") == "id");
    CHECK(err.at("kind") == "not_found");
    const Reply beast404 = get(f.port, "/api/runs/999/samples.csv");
    CHECK(beast404.status == 404);
    CHECK(beast404.json_body().at("kind") == "not_found");

    // Keep-alive after a streamed answer, HEAD or GET: the next requests on the same connection
    // are answered (a HEAD that sent body bytes would break the next parse).
    net::io_context ioc;
    beast::tcp_stream stream(ioc);
    stream.connect(net::ip::tcp::endpoint(net::ip::make_address("127.0.0.1"), f.port));
    stream.expires_after(std::chrono::seconds(20));
    beast::flat_buffer buffer;
    const std::string csv_target = "/api/runs/" + std::to_string(id) + "/samples.csv";
    const std::vector<std::pair<http::verb, std::string>> requests = {
        {http::verb::head, csv_target}, {http::verb::get, csv_target}, {http::verb::get, "/api/health"}};
    for (const auto& [verb, target] : requests) {
        http::request<http::empty_body> req{verb, target, 11};
        req.set(http::field::host, "127.0.0.1:" + std::to_string(f.port));
        http::write(stream, req);
        http::response_parser<http::string_body> parser;
        parser.body_limit(64u << 20);
        parser.skip(verb == http::verb::head);
        http::read(stream, buffer, parser);
        INFO(target);
        CHECK(parser.get().result_int() == 200);
        CHECK(parser.get().keep_alive());
        if (target == "/api/health") CHECK(json::parse(parser.get().body()).at("status") == "ok");
        else if (verb == http::verb::get) CHECK(parser.get().body() == expected);
        else CHECK(parser.get().chunked());
    }
}

TEST_CASE("a bad run spec is a 400 naming the field, the server goes on", "[server][lab]") {
    LabFixture f;
    json bad = lqr1_run(false);
    bad["dt_s"] = 0.5;
    const Reply r = call(f.port, http::verb::post, "/api/runs", bad.dump());
    CHECK(r.status == 400);
    CHECK(r.json_body().at("field") == "dt_s");
    bad = lqr1_run(false);
    bad["x0"] = {1, 2};
    CHECK(call(f.port, http::verb::post, "/api/runs", bad.dump()).json_body().at("field") == "x0");
    CHECK(call(f.port, http::verb::post, "/api/runs", "{not json").status == 400);
    CHECK(get(f.port, "/api/health").status == 200);
}

namespace {
// Reads a run's stream to its end: every row must come once, in order (first_index equal to
// the next row expected), unless a "dropped" notice says where it resumes. Returns the rows
// received; `done` gets the done message, `notices` the dropped notices.
struct StreamLog {
    std::int64_t first_row = -1, next = 0, rows = 0, frames = 0;
    json done;
    std::vector<json> notices;
    std::vector<double> t;
};
StreamLog read_stream(WsClient& ws, double dt_s) {
    StreamLog log;
    for (;;) {
        const json m = json::parse(ws.read());
        const std::string type = m.at("type");
        if (type == "done") {
            log.done = m;
            break;
        }
        if (type == "dropped") {
            log.notices.push_back(m);
            log.next = m.at("resume_index");
            continue;
        }
        REQUIRE(type == "samples");
        const std::int64_t first = m.at("first_index");
        const auto& t = m.at("t");
        if (log.first_row < 0) {
            log.first_row = first;
            log.next = first;
        }
        REQUIRE(first == log.next);  // no gap, no repeat
        for (std::size_t i = 0; i < t.size(); ++i) {
            const double expected = dt_s * static_cast<double>(first + static_cast<std::int64_t>(i));
            if (t[i].get<double>() != Approx(expected).margin(1e-9)) FAIL("row " << first + i << " has t = " << t[i]);
        }
        log.next = first + static_cast<std::int64_t>(t.size());
        log.rows += static_cast<std::int64_t>(t.size());
        ++log.frames;
    }
    // A run's stream ends with done, then the server closes it.
    beast::error_code ec;
    ws.buffer.consume(ws.buffer.size());
    ws.ws.read(ws.buffer, ec);
    CHECK(ec == websocket::error::closed);
    return log;
}
}  // namespace

TEST_CASE("a 20 s realtime run: every sample reaches a fast client in order, late joiners replay or join live",
          "[server][lab]") {
    LabFixture f;
    const Reply created = call(f.port, http::verb::post, "/api/runs", lqr1_run(true, 20).dump());
    REQUIRE(created.status == 201);
    const std::int64_t id = created.json_body().at("id");
    const std::string path = "/ws/runs/" + std::to_string(id);
    WsClient first;
    first.connect(f.port, path);  // from=start: replay, then live
    StreamLog a;
    std::thread reader([&] { a = read_stream(first, 0.001); });
    // 5 s in: one client replays from the start, another joins live.
    std::this_thread::sleep_for(std::chrono::seconds(5));
    WsClient late, live;
    late.connect(f.port, path + "?from=start");
    live.connect(f.port, path + "?from=now");
    StreamLog b, c;
    std::thread reader_b([&] { b = read_stream(late, 0.001); });
    std::thread reader_c([&] { c = read_stream(live, 0.001); });
    reader.join();
    reader_b.join();
    reader_c.join();
    for (const StreamLog* log : {&a, &b}) {
        CHECK(log->first_row == 0);
        CHECK(log->rows == 20001);
        CHECK(log->notices.empty());
        CHECK(log->done.at("status") == "completed");
    }
    CHECK(c.first_row > 4000);  // joined about 5 s in
    CHECK(c.first_row < 7000);
    CHECK(c.next == 20001);
    CHECK(c.notices.empty());
    CHECK(c.done.at("status") == "completed");
    const json run = f.wait_final(id);
    CHECK(run.at("timing").at("realtime") == true);
    CHECK(run.at("timing").at("samples") == 20001);
    CHECK(run.at("stream").at("frames_dropped") == 0);
    CHECK(a.done.at("metrics") == run.at("metrics"));
    WARN("20 s realtime run: lateness p50 "
         << run["timing"]["lateness_p50_us"] << " us, p99 " << run["timing"]["lateness_p99_us"] << " us, max "
         << run["timing"]["lateness_max_us"] << " us, overruns " << run["timing"]["overruns"]
         << ", frames to the first client " << a.frames);
    // A finished run replays in full and ends with done; from=now gets done alone.
    WsClient again, now;
    again.connect(f.port, path);
    const StreamLog d = read_stream(again, 0.001);
    CHECK(d.rows == 20001);
    CHECK(d.frames == 21);  // 1000-row replay frames
    CHECK(d.done.at("metrics") == run.at("metrics"));
    now.connect(f.port, path + "?from=now");
    const StreamLog e = read_stream(now, 0.001);
    CHECK(e.rows == 0);
    CHECK(e.done.at("status") == "completed");
}

TEST_CASE("a slow WebSocket client loses frames, counted and announced, not the run nor the other clients",
          "[server][lab]") {
    // 64 KiB may wait per client: about 0.25 s of a 1 kHz run.
    LabFixture f(64u << 10);
    const Reply created = call(f.port, http::verb::post, "/api/runs", lqr1_run(true, 6).dump());
    REQUIRE(created.status == 201);
    const std::int64_t id = created.json_body().at("id");
    const std::string path = "/ws/runs/" + std::to_string(id);
    // The slow client: a 4 KiB receive buffer, and it reads nothing until the run is over.
    WsClient slow;
    auto& sock = beast::get_lowest_layer(slow.ws).socket();
    sock.open(net::ip::tcp::v4());
    sock.set_option(net::socket_base::receive_buffer_size(4096));
    slow.connect(f.port, path + "?from=now");
    WsClient fast;
    fast.connect(f.port, path);
    StreamLog fl;
    std::thread reader([&] { fl = read_stream(fast, 0.001); });
    const json run = f.wait_final(id, 60);
    reader.join();
    REQUIRE(run.at("status") == "completed");
    CHECK(run.at("samples") == 6001);
    CHECK(fl.rows == 6001);  // the fast client lost nothing
    CHECK(fl.notices.empty());
    // Now the slow client reads what it was sent: rows, gaps announced, then done.
    beast::get_lowest_layer(slow.ws).expires_after(std::chrono::seconds(60));
    const StreamLog sl = read_stream(slow, 0.001);
    REQUIRE_FALSE(sl.notices.empty());
    std::int64_t lost_rows = 0, lost_frames = 0;
    for (const json& n : sl.notices) {
        lost_rows += n.at("rows").get<std::int64_t>();
        lost_frames += n.at("frames").get<std::int64_t>();
    }
    CHECK(sl.rows + lost_rows == 6001 - sl.first_row);
    CHECK(sl.notices.back().at("total_frames") == lost_frames);
    CHECK(sl.done.at("status") == "completed");
    CHECK(get(f.port, "/api/runs/" + std::to_string(id)).json_body().at("stream").at("frames_dropped") == lost_frames);
    WARN("slow client: received " << sl.rows << " rows, lost " << lost_rows << " rows in " << lost_frames
                                  << " frames; run overruns " << run["timing"]["overruns"]);
    CHECK(get(f.port, "/api/health").status == 200);
}

TEST_CASE("PATCH /api/runs/{id} renames a run, refusing anything but a string name", "[server][lab]") {
    LabFixture f;
    const std::int64_t id = call(f.port, http::verb::post, "/api/runs", lqr1_run(false, 1).dump()).json_body().at("id");
    const std::string path = "/api/runs/" + std::to_string(id);
    const Reply ok = call(f.port, http::verb::patch, path, R"({"name": "LQR1, second try"})");
    CHECK(ok.status == 200);
    CHECK(ok.json_body().at("name") == "LQR1, second try");
    CHECK(get(f.port, path).json_body().at("name") == "LQR1, second try");
    const Reply wrong_type = call(f.port, http::verb::patch, path, R"({"name": 7})");
    CHECK(wrong_type.status == 400);
    CHECK(wrong_type.json_body().at("field") == "name");
    const Reply other_field = call(f.port, http::verb::patch, path, R"({"name": "x", "status": "completed"})");
    CHECK(other_field.status == 400);
    CHECK(other_field.json_body().at("field") == "status");
    CHECK(call(f.port, http::verb::patch, path, "[1]").status == 400);
    CHECK(call(f.port, http::verb::patch, "/api/runs/999", R"({"name": "x"})").status == 404);
    CHECK(get(f.port, path).json_body().at("name") == "LQR1, second try");
}

TEST_CASE("stopping a realtime run stores it as stopped with its samples", "[server][lab]") {
    LabFixture f;
    const std::int64_t id = call(f.port, http::verb::post, "/api/runs", lqr1_run(true, 20).dump()).json_body().at("id");
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    CHECK(call(f.port, http::verb::post, "/api/runs/" + std::to_string(id) + "/stop").status == 202);
    const json run = f.wait_final(id);
    CHECK(run.at("status") == "stopped");
    CHECK(run.at("samples").get<int>() > 100);
    CHECK(run.at("samples").get<int>() < 20001);
}

TEST_CASE("kill -9 during a realtime run: on restart the run is interrupted, its samples kept, others untouched",
          "[server][lab]") {
    const fs::path base = fs::temp_directory_path() / ("fulcrum-kill-test-" + std::to_string(::getpid()));
    fs::remove_all(base);
    fs::create_directories(base);
    const std::string db = (base / "fulcrum.db").string();
    std::int64_t done_id = 0;
    {
        // A completed run first, in this process.
        Config c;
        c.port = 0;
        Server s(c);
        fulcrum::server::Lab lab(s, db);
        s.start();
        done_id = call(s.port(), http::verb::post, "/api/runs", lqr1_run(false, 2).dump()).json_body().at("id");
        const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(30);
        while (get(s.port(), "/api/runs/" + std::to_string(done_id)).json_body().at("status") != "completed" &&
               std::chrono::steady_clock::now() < until)
            std::this_thread::sleep_for(std::chrono::milliseconds(10));
        lab.stop_all();
        s.stop();
    }
    const pid_t child = fork();
    REQUIRE(child >= 0);
    if (child == 0) {
        // The child serves a realtime run and is killed in the middle of it.
        Config c;
        c.port = 0;
        Server s(c);
        fulcrum::server::Lab lab(s, db);
        s.start();
        call(s.port(), http::verb::post, "/api/runs", lqr1_run(true, 20).dump());
        std::this_thread::sleep_for(std::chrono::seconds(60));
        _exit(0);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2600));  // past t_b = 1.85 s of LQR1
    kill(child, SIGKILL);
    int status = 0;
    waitpid(child, &status, 0);
    {
        Config c;
        c.port = 0;
        Server s(c);
        fulcrum::server::Lab lab(s, db);
        s.start();
        REQUIRE(lab.maintenance_idle(30));  // recovery runs in the background, after the server listens
        const json runs = get(s.port(), "/api/runs").json_body().at("runs");
        REQUIRE(runs.size() == 2);
        const json killed = runs.at(0);
        CHECK(killed.at("status") == "interrupted");
        const int kept = killed.at("samples");
        CHECK(kept > 1900);  // about 2.5 s at 1 kHz were written
        CHECK(kept < 20001);
        // Scored from the kept samples: balanced by then, too short for the 10 s I_p window.
        CHECK(killed.at("metrics").at("balance_time_s").get<double>() == Approx(1.849).margin(0.01));
        CHECK(killed.at("metrics").at("deviation_index").is_null());
        CHECK(killed.at("metrics").at("reasons").contains("deviation_index"));
        const Reply csv = get(s.port(), "/api/runs/" + std::to_string(killed.at("id").get<int>()) + "/samples.csv");
        CHECK(std::count(csv.body.begin(), csv.body.end(), '\n') == kept + 1);
        const json other = get(s.port(), "/api/runs/" + std::to_string(done_id)).json_body();
        CHECK(other.at("status") == "completed");
        CHECK(other.at("samples") == 2001);
        lab.stop_all();
        s.stop();
    }
    std::error_code ec;
    fs::remove_all(base, ec);
}

// ---- one layout, one plant interface ------------------------------------------------------

namespace {
json names_of(const fulcrum::core::SampleLayout& l) { return l.names(); }
}  // namespace

TEST_CASE("the column layout is defined once: API, store, CSV and WebSocket frames follow the one SampleLayout",
          "[server][lab][layout]") {
    LabFixture f;
    json spec = lqr1_run(false, 2);
    const fulcrum::core::SampleLayout layout = fulcrum::requests::prepare_run(spec).layout;
    const json meta = fulcrum::requests::layout_json(layout);
    REQUIRE(layout.width() == 13);
    const std::int64_t id = call(f.port, http::verb::post, "/api/runs", spec.dump()).json_body().at("id");
    const json run = f.wait_final(id);
    REQUIRE(run.at("status") == "completed");
    CHECK(run.at("columns") == names_of(layout));
    CHECK(run.at("layout") == meta);
    // The store.
    const auto row = f.lab->store().get(id);
    REQUIRE(row);
    CHECK(json(row->columns) == names_of(layout));
    CHECK(row->layout == meta);
    // The CSV: the header is the layout's names, every row has its width, mode is an integer.
    const Reply csv = get(f.port, "/api/runs/" + std::to_string(id) + "/samples.csv");
    std::istringstream in(csv.body);
    std::string line;
    std::getline(in, line);
    std::string header;
    fulcrum::core::append_csv_header(header, layout);
    CHECK(line + "\n" == header);
    std::size_t rows = 0;
    while (std::getline(in, line)) {
        ++rows;
        if (std::count(line.begin(), line.end(), ',') != 12) FAIL("row " << rows << " has the wrong width: " << line);
        const std::string mode = line.substr(line.rfind(',') + 1);
        if (mode.find('.') != std::string::npos) FAIL("mode is not an integer in row " << rows);
    }
    CHECK(rows == 2001);
    // The WebSocket frames carry the same meta and one array per column name.
    WsClient ws;
    ws.connect(f.port, "/ws/runs/" + std::to_string(id) + "?from=start");
    const json frame = json::parse(ws.read());
    REQUIRE(frame.at("type") == "samples");
    CHECK(frame.at("layout") == meta);
    for (const auto& c : layout.columns()) CHECK(frame.contains(c.name));
    CHECK(frame.size() == layout.width() + 3);  // + type, first_index, layout
}

TEST_CASE("crash recovery reads stored rows by the layout, and refuses columns that are not its layout",
          "[server][lab][layout]") {
    const fs::path base = fs::temp_directory_path() / ("fulcrum-recovery-test-" + std::to_string(::getpid()));
    fs::remove_all(base);
    fs::create_directories(base);
    const std::string db = (base / "fulcrum.db").string();
    json spec = lqr1_run(false, 3);
    spec.erase("name");
    const auto sim = fulcrum::requests::simulate(spec);
    const auto& layout = sim.run.layout;
    const std::int64_t kept = 2500;  // past t_b = 1.85 s
    std::vector<double> rows(sim.recording->row(0),
                             sim.recording->row(0) + kept * static_cast<std::int64_t>(layout.width()));
    json shuffled = fulcrum::requests::layout_json(layout);
    std::swap(shuffled[1], shuffled[2]);  // x_c and theta trade places: not this spec's layout
    std::int64_t good = 0, bad = 0;
    {
        fulcrum::db::RunStore store(db);
        good = store.create_run("crashed", "seesaw", spec, fulcrum::requests::layout_json(layout));
        bad = store.create_run("crashed, shuffled", "seesaw", spec, shuffled);
        for (const auto id : {good, bad}) {
            store.set_status(id, "running");
            store.append_samples(id, 0, rows.data(), kept, static_cast<int>(layout.width()));
        }
    }  // the process "dies" with both runs running
    fulcrum::test::LogCapture log(fulcrum::log::level());
    {
        Config c;
        c.port = 0;
        Server s(c);
        fulcrum::server::Lab lab(s, db);
        REQUIRE(lab.maintenance_idle(30));  // recovery runs in the background
        const auto g = lab.store().get(good), b = lab.store().get(bad);
        REQUIRE(g);
        REQUIRE(b);
        CHECK(g->status == "interrupted");
        const auto rec = fulcrum::core::Recording::from_rows(layout, rows);
        const json expected = fulcrum::requests::summarize(sim.run, *rec)["metrics"];
        CHECK(g->metrics == expected);
        CHECK(g->metrics.at("balance_time_s").get<double>() == Approx(1.849).margin(0.01));
        CHECK(b->status == "interrupted");
        CHECK(b->metrics.is_null());  // kept, samples and all, but not scored by the wrong columns
        CHECK(b->sample_count == kept);
    }
    log.stop();
    const auto logged = log.lines();
    const bool warned = std::any_of(logged.begin(), logged.end(), [&](const std::string& l) {
        return l.find("[run " + std::to_string(bad) + "]") != std::string::npos &&
               l.find("not the layout") != std::string::npos;
    });
    CHECK(warned);
    std::error_code ec;
    fs::remove_all(base, ec);
}

TEST_CASE("a plant registered by the tests is listed, designed and run through the API like the rigs",
          "[server][lab][test_plant]") {
    fulcrum::test::register_test_plant();
    LabFixture f;
    const json plants = get(f.port, "/api/plants").json_body();
    const auto it = std::find_if(plants.begin(), plants.end(), [](const json& p) { return p.at("id") == "test_cart"; });
    REQUIRE(it != plants.end());
    CHECK(it->at("states") == json({"p", "v"}));
    const json detail = get(f.port, "/api/plants/test_cart").json_body();
    CHECK(detail.at("linearization").at("upright").at("controllable") == true);
    const json spec = {{"plant", "test_cart"},
                       {"duration_s", 4},
                       {"x0", it->at("presets").at(0).at("x0")},
                       {"controller", {{"method", "place"}, {"poles", it->at("default_design").at("poles")}}},
                       {"realtime", false}};
    const Reply created = call(f.port, http::verb::post, "/api/runs", spec.dump());
    INFO(created.body);
    REQUIRE(created.status == 201);
    const json run = f.wait_final(created.json_body().at("id"));
    REQUIRE(run.at("status") == "completed");
    CHECK(run.at("plant") == "test_cart");
    CHECK(run.at("columns") == json({"t", "p", "v", "u", "p_hat", "v_hat", "p_meas", "mode"}));
    const json& checks = run.at("metrics").at("checks");
    REQUIRE(checks.size() == 2);
    CHECK(checks.at(0).at("pass") == true);
    CHECK(checks.at(0).at("label") == "t_b < 3 s");
}
