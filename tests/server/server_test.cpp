// The lab server end to end: a real Server on 127.0.0.1 (port 0), real clients (Beast's
// synchronous HTTP and WebSocket clients, and curl when installed).
#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <catch2/catch.hpp>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "core/log/logger.hpp"
#include "requests/design.hpp"
#include "server/router.hpp"
#include "server/server.hpp"
#include "support/child_process.hpp"
#include "support/http_client.hpp"
#include "support/log_capture.hpp"
#include "support/seed_values.hpp"

namespace {

using namespace fulcrum::test;
using fulcrum::server::Config;
using fulcrum::server::Server;

// A web root with index.html and app.js, a secret next to it and a symlink pointing out.
fs::path make_web_root() {
    const fs::path base = fs::temp_directory_path() / ("fulcrum-server-test-" + std::to_string(::getpid()));
    fs::remove_all(base);
    fs::create_directories(base / "web" / "js");
    std::ofstream(base / "web" / "index.html") << "<!doctype html><title>Fulcrum</title>";
    std::ofstream(base / "web" / "js" / "app.js") << "console.log('fulcrum');";
    std::ofstream(base / "secret.txt") << "top secret";
    std::error_code ec;
    fs::create_symlink(base / "secret.txt", base / "web" / "link.txt", ec);
    return base;
}

// The WebSocket these tests talk to: text frames echoed back, sessions on topic "echo".
// The served product has no such route (a client that sends and never reads made it grow
// without bound); the tests add it to their own Server.
void add_echo(fulcrum::server::Router& router) {
    router.add_websocket("/ws/echo", [](const fulcrum::server::Request&, const fulcrum::server::Params&) {
        fulcrum::server::WebSocketRoute route;
        route.topic = "echo";
        route.on_text = [](const std::string& text, const std::function<void(std::string)>& reply) { reply(text); };
        return route;
    });
}

struct Fixture {
    // `routes`: more routes for the test, added before start().
    Fixture(std::string token = "", Config c = {}, const std::function<void(fulcrum::server::Router&)>& routes = {}) {
        base = make_web_root();
        c.host = "127.0.0.1";
        c.port = 0;
        c.web_root = (base / "web").string();
        c.token = std::move(token);
        server = std::make_unique<Server>(c);
        add_echo(server->router());
        if (routes) routes(server->router());
        server->start();
        port = server->port();
    }
    ~Fixture() {
        server.reset();
        std::error_code ec;
        fs::remove_all(base, ec);
    }
    fs::path base;
    std::unique_ptr<Server> server;
    unsigned short port = 0;
};

json lqr1_request() {
    const json& seesaw = fulcrum::test::seed_values().at("seesaw");
    const json& lqr1 = seesaw.at("lqr").at(0);
    REQUIRE(lqr1.at("name") == "LQR1");
    return {{"model", {{"A", seesaw.at("A")}, {"B", seesaw.at("B")}}},
            {"method", "lqr"},
            {"Q_diag", lqr1.at("Q_diag")},
            {"R", seesaw.at("lqr_R")}};
}

}  // namespace

TEST_CASE("GET /api/health answers ok with the version", "[server]") {
    Fixture f;
    const Reply r = get(f.port, "/api/health");
    CHECK(r.status == 200);
    CHECK(r.header("Content-Type") == "application/json");
    CHECK(r.header("Keep-Alive") == "timeout=5");  // the header deadline, so clients close idle ones first
    CHECK(r.json_body() == json({{"status", "ok"}, {"version", "0.1.0"}}));
}

TEST_CASE("GET /api/plants lists the three rigs, one plant adds its linearization", "[server]") {
    Fixture f;
    json list = get(f.port, "/api/plants").json_body();
    REQUIRE(list.is_array());
    // The built-in rigs come first; this program's other tests may have registered the
    // test-only plant after them (lab_test.cpp).
    REQUIRE(list.size() >= 3);
    list.erase(list.begin() + 3, list.end());
    std::vector<std::string> ids;
    for (const auto& p : list) {
        ids.push_back(p.at("id"));
        CHECK(p.at("inputs") == json::array({"V"}));
        CHECK(p.at("states").size() == p.at("units").size());
        CHECK(p.at("limits").at("saturation_v").get<double>() > 0);
        CHECK_FALSE(p.at("parameters").empty());
        for (const auto& q : p.at("parameters"))
            for (const char* key : {"name", "value", "unit", "description"}) CHECK(q.contains(key));
        CHECK_FALSE(p.contains("linearization"));
    }
    CHECK(ids == std::vector<std::string>{"seesaw", "qube", "furuta"});

    const Reply r = get(f.port, "/api/plants/seesaw");
    REQUIRE(r.status == 200);
    const json seesaw = r.json_body();
    CHECK(seesaw.at("states") == fulcrum::test::seed_values().at("seesaw").at("states"));
    const json& up = seesaw.at("linearization").at("upright");
    const auto& seed = fulcrum::test::seed_values().at("seesaw");
    CHECK(fulcrum::test::rel_error(fulcrum::test::to_matrix(up.at("A")), fulcrum::test::to_matrix(seed.at("A"))) <
          1e-9);
    CHECK(fulcrum::test::rel_error(fulcrum::test::to_matrix(up.at("B")), fulcrum::test::to_matrix(seed.at("B"))) <
          1e-9);
    CHECK(fulcrum::test::pole_set_rel_error(fulcrum::test::to_poles(up.at("open_loop_poles")),
                                            fulcrum::test::to_poles(seed.at("open_loop_poles"))) < 1e-8);
    CHECK(up.at("controllable") == true);
    CHECK(up.at("ctrb_rank") == 4);

    const json qube = get(f.port, "/api/plants/qube").json_body();
    CHECK(qube.at("linearization").contains("downright"));

    const Reply missing = get(f.port, "/api/plants/segway");
    CHECK(missing.status == 404);
    CHECK(missing.json_body().at("field") == "id");
}

TEST_CASE("POST /api/plants/{id}/model linearizes with edited parameters, a bad one is a 400 naming it", "[server]") {
    Fixture f;
    const json defaults = get(f.port, "/api/plants/seesaw").json_body();
    const Reply same = call(f.port, http::verb::post, "/api/plants/seesaw/model", "{}");
    REQUIRE(same.status == 200);
    CHECK(same.json_body() == defaults);
    // A heavier cart: the model changes, and it equals what design sees for the same params.
    const json params = {{"params", {{"m_c", 0.8}}}};
    const Reply heavier = call(f.port, http::verb::post, "/api/plants/seesaw/model", params.dump());
    REQUIRE(heavier.status == 200);
    const json lin = heavier.json_body().at("linearization").at("upright");
    CHECK(lin.at("A") != defaults.at("linearization").at("upright").at("A"));
    const json d = fulcrum::requests::design(
        {{"plant", "seesaw"}, {"params", {{"m_c", 0.8}}}, {"Q_diag", {1, 1, 0, 0}}, {"R", 1}});
    CHECK(lin.at("A") == d.at("linearization").at("A"));
    CHECK(lin.at("B") == d.at("linearization").at("B"));
    const Reply bad = call(f.port, http::verb::post, "/api/plants/seesaw/model", R"({"params": {"m_x": 1}})");
    CHECK(bad.status == 400);
    CHECK(bad.json_body().at("field") == "params.m_x");
    CHECK(call(f.port, http::verb::post, "/api/plants/seesaw/model", R"({"plant": "qube"})").status == 400);
    CHECK(call(f.port, http::verb::post, "/api/plants/nope/model", "{}").status == 404);
}

TEST_CASE("POST /api/design answers exactly requests::design, a bad Q is a 400 naming Q_diag", "[server]") {
    Fixture f;
    const json request = lqr1_request();
    const Reply r = call(f.port, http::verb::post, "/api/design", request.dump());
    REQUIRE(r.status == 200);
    CHECK(r.json_body() == fulcrum::requests::design(request));
    const auto& seed = fulcrum::test::seed_values().at("seesaw").at("lqr").at(0);
    CHECK(fulcrum::test::rel_error(fulcrum::test::to_matrix(r.json_body().at("K")),
                                   fulcrum::test::to_matrix(seed.at("K"))) < 1e-6);

    json bad = request;
    bad["Q_diag"] = {2000, -6000, 0, 0};
    const Reply e = call(f.port, http::verb::post, "/api/design", bad.dump());
    CHECK(e.status == 400);
    const json err = e.json_body();
    CHECK(err.at("field") == "Q_diag");
    CHECK(err.contains("error"));
    CHECK(err.contains("kind"));

    const Reply short_q = call(f.port, http::verb::post, "/api/design",
                               json({{"model", request["model"]}, {"Q_diag", {1, 2}}, {"R", 1}}).dump());
    CHECK(short_q.status == 400);
    CHECK(short_q.json_body().at("field") == "Q_diag");
}

TEST_CASE("bad requests get JSON errors and the server keeps answering", "[server]") {
    Fixture f;
    SECTION("bad JSON is 400") {
        const Reply r = call(f.port, http::verb::post, "/api/design", "{\"model\": [1, 2,");
        CHECK(r.status == 400);
        CHECK(r.json_body().at("field") == "body");
        const Reply inf = call(f.port, http::verb::post, "/api/design", "{\"R\": 1e999}");
        CHECK(inf.status == 400);
        const Reply bytes = call(f.port, http::verb::post, "/api/design", std::string("{\"\xff\xfe\": 1}"));
        CHECK(bytes.status == 400);
        CHECK_NOTHROW(bytes.json_body());
    }
    SECTION("unknown route is 404") {
        const Reply r = get(f.port, "/api/nope");
        CHECK(r.status == 404);
        CHECK(r.json_body().contains("error"));
        CHECK(r.json_body().contains("field"));
    }
    SECTION("wrong method on a known route is 405 with Allow") {
        const Reply r = call(f.port, http::verb::delete_, "/api/health");
        CHECK(r.status == 405);
        CHECK(r.header("Allow") == "GET, HEAD");
        const Reply d = get(f.port, "/api/design");
        CHECK(d.status == 405);
        CHECK(d.header("Allow") == "POST");
    }
    SECTION("a 2 MiB body is 413") {
        const Reply r = call(f.port, http::verb::post, "/api/design", std::string(2u << 20, ' '));
        CHECK(r.status == 413);
        CHECK(r.json_body().at("field") == "body");
    }
    SECTION("garbage on the socket") {
        net::io_context ioc;
        net::ip::tcp::socket s(ioc);
        s.connect(net::ip::tcp::endpoint(net::ip::make_address("127.0.0.1"), f.port));
        net::write(s, net::buffer(std::string("\x01\x02 NOT HTTP\r\n\r\n")));
        std::string got(512, '\0');
        beast::error_code ec;
        const std::size_t n = s.read_some(net::buffer(got), ec);
        CHECK(got.substr(0, std::min<std::size_t>(n, 12)) == "HTTP/1.1 400");
    }
    SECTION("plain GET of a WebSocket endpoint") { CHECK(get(f.port, "/ws/echo").status == 426); }
    CHECK(get(f.port, "/api/health").status == 200);
}

TEST_CASE("the router alone: pattern routes, 405, errors as JSON, handler exceptions as 500", "[server]") {
    fulcrum::server::Router router({});
    router.add("GET", "/api/runs/{id}", [](const fulcrum::server::Request&, const fulcrum::server::Params& p) {
        return fulcrum::server::json_response(200, {{"id", p.at("id")}});
    });
    router.add("GET", "/api/boom",
               [](const fulcrum::server::Request&, const fulcrum::server::Params&) -> fulcrum::server::Response {
                   throw std::logic_error("boom");
               });
    fulcrum::server::Request req{"GET", "/api/runs/r%2012?x=1", {}, ""};
    const auto r = router.handle(req);
    CHECK(r.status == 200);
    CHECK(json::parse(r.body).at("id") == "r 12");
    req.target = "/api/boom";
    const auto boom = router.handle(req);
    CHECK(boom.status == 500);
    CHECK(json::parse(boom.body).at("error") == "internal error: boom");
    req.method = "POST";
    req.target = "/api/runs/7";
    CHECK(router.handle(req).status == 405);
}

TEST_CASE("with a token, /api and /ws need the bearer token", "[server]") {
    Fixture f("s3cret");
    CHECK(get(f.port, "/api/health").status == 401);
    CHECK(get(f.port, "/api/health", {{"Authorization", "Bearer wrong"}}).status == 401);
    CHECK(get(f.port, "/api/nope").status == 401);
    const Reply ok = get(f.port, "/api/health", {{"Authorization", "Bearer s3cret"}});
    CHECK(ok.status == 200);
    CHECK(ok.json_body().at("status") == "ok");

    WsClient refused;
    CHECK_THROWS(refused.connect(f.port, "/ws/echo"));
    CHECK(upgrade(f.port, "/ws/echo").status == 401);
    CHECK(upgrade(f.port, "/ws/echo", {{"Authorization", "Bearer s3cret"}}).status == 101);
    WsClient with_token;
    with_token.connect(f.port, "/ws/echo?token=s3cret");
    with_token.write("hi");
    CHECK(with_token.read() == "hi");
}

TEST_CASE("binding beyond loopback without a token is refused", "[server]") {
    Config c;
    c.host = "0.0.0.0";
    c.port = 0;
    Server s(c);
    CHECK_THROWS_WITH(s.start(), Catch::Contains("without a token"));
    Config bad;
    bad.host = "not-an-address";
    bad.port = 0;
    Server b(bad);
    CHECK_THROWS_WITH(b.start(), Catch::Contains("not an IP address"));
}

TEST_CASE("WebSocket upgrades check Origin", "[server]") {
    Fixture f;
    WsClient evil;
    const std::string port = std::to_string(f.port);
    CHECK_THROWS(evil.connect(f.port, "/ws/echo", "http://evil.example:" + port));
    const Reply refused = upgrade(f.port, "/ws/echo", {{"Origin", "http://evil.example:" + port}});
    CHECK(refused.status == 403);
    CHECK(refused.json_body().at("field") == "Origin");
    CHECK(upgrade(f.port, "/ws/echo", {{"Origin", "http://127.0.0.1:1"}}).status == 403);
    CHECK(upgrade(f.port, "/ws/echo", {{"Origin", "null"}}).status == 403);
    WsClient own;
    own.connect(f.port, "/ws/echo", "http://127.0.0.1:" + std::to_string(f.port));
    own.write("same origin");
    CHECK(own.read() == "same origin");
    WsClient unknown;
    CHECK_THROWS(unknown.connect(f.port, "/ws/nothing-here"));
    CHECK(upgrade(f.port, "/ws/nothing-here").status == 404);
}

TEST_CASE("static files are served from the web root and never from outside it", "[server]") {
    Fixture f;
    const Reply index = get(f.port, "/");
    CHECK(index.status == 200);
    CHECK(index.header("Content-Type") == "text/html; charset=utf-8");
    CHECK(index.body.find("<title>Fulcrum</title>") != std::string::npos);
    const Reply js = get(f.port, "/js/app.js");
    CHECK(js.status == 200);
    CHECK(js.header("Content-Type") == "text/javascript; charset=utf-8");
    CHECK(js.body == "console.log('fulcrum');");
    for (const char* target :
         {"/../secret.txt", "/js/../../secret.txt", "/%2e%2e/secret.txt", "/%2E%2E%2fsecret.txt",
          "/js/%2e%2e/%2e%2e/secret.txt", "//etc/passwd", "/link.txt", "/missing.html", "/%zz", "/js/app.js%00.html"}) {
        INFO(target);
        const Reply r = get(f.port, target);
        CHECK(r.status == 404);
        CHECK(r.body.find("top secret") == std::string::npos);
        CHECK(r.json_body().contains("error"));
    }
    CHECK(call(f.port, http::verb::post, "/index.html", "{}").status == 405);
}

TEST_CASE("/ws/echo round trips with several concurrent clients, SharedState reaches them by topic", "[server]") {
    Fixture f;
    constexpr int kClients = 6, kMessages = 50;
    std::vector<std::unique_ptr<WsClient>> clients;
    for (int i = 0; i < kClients; ++i) {
        clients.push_back(std::make_unique<WsClient>());
        clients.back()->connect(f.port, "/ws/echo");
    }
    std::vector<int> ok(kClients, 0);
    std::vector<std::thread> threads;
    for (int i = 0; i < kClients; ++i)
        threads.emplace_back([&, i] {
            try {
                for (int k = 0; k < kMessages; ++k) {
                    const std::string m = "client " + std::to_string(i) + " message " + std::to_string(k);
                    clients[i]->write(m);
                    if (clients[i]->read() == m) ++ok[i];
                }
            } catch (const std::exception&) {
            }
        });
    for (auto& t : threads) t.join();
    for (int i = 0; i < kClients; ++i) CHECK(ok[i] == kMessages);

    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    while (f.server->state().count("echo") < kClients && std::chrono::steady_clock::now() < deadline)
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    REQUIRE(f.server->state().count("echo") == kClients);
    CHECK(f.server->state().send("echo", "broadcast") == kClients);
    CHECK(f.server->state().send("run:none", "nobody") == 0);
    for (auto& c : clients) CHECK(c->read() == "broadcast");

    clients.front()->ws.close(websocket::close_code::normal);
    clients.erase(clients.begin());
    const auto gone = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    while (f.server->state().count("echo") != kClients - 1 && std::chrono::steady_clock::now() < gone)
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    CHECK(f.server->state().count("echo") == kClients - 1);
}

TEST_CASE("a WebSocket client that sends and never reads is closed once its queue passes ws_max_queue_bytes",
          "[server]") {
    fulcrum::test::LogCapture log;
    const long rss0 = proc_status_kib(::getpid(), "VmRSS");
    long peak = rss0;
    int sent = 0;
    std::string why;
    {
        Fixture f;  // the defaults: ws_max_queue_bytes 4 MiB
        WsClient c;
        c.connect(f.port, "/ws/echo");
        const std::string frame(512 * 1024, 'e');  // each answered with as much
        const auto t0 = std::chrono::steady_clock::now();
        // 200 frames (100 MiB of answers) or 20 s: before the cap by bytes, 4,096 answers could
        // queue (2 GiB of them here).
        try {
            for (; sent < 200 && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(20); ++sent) {
                c.write(frame);
                if (sent % 10 == 0) peak = std::max(peak, proc_status_kib(::getpid(), "VmRSS"));
            }
        } catch (const std::exception& e) {
            why = e.what();
        }
        peak = std::max(peak, proc_status_kib(::getpid(), "VmRSS"));
        CHECK(get(f.port, "/api/health").status == 200);  // the others are served
    }
    log.stop();
    std::printf("echo flood: %d frames of 512 KiB sent, then \"%s\"; RSS %ld -> %ld MiB\n", sent, why.c_str(),
                rss0 / 1024, peak / 1024);
    INFO("sent " << sent << " frames of 512 KiB, then: " << why << "; this process's RSS " << rss0 / 1024 << " -> "
                 << peak / 1024 << " MiB");
    CHECK(sent < 200);
    CHECK_FALSE(why.empty());
    CHECK(peak - rss0 < 64 * 1024);
    const auto lines = log.lines();
    CHECK(std::count_if(lines.begin(), lines.end(), [](const std::string& l) {
              return l.find("too slow a reader") != std::string::npos &&
                     l.find("ws_max_queue_bytes") != std::string::npos;
          }) >= 1);
}

TEST_CASE("a route's own body limit is asked once its header is read: bigger bodies there, 413 elsewhere", "[server]") {
    Config c;
    c.body_limit = 64 * 1024;
    Fixture f("", c, [](fulcrum::server::Router& router) {
        // The shape of the import of a run's CSV: a route whose bodies may pass body_limit.
        router.add("POST", "/api/upload/{name}", [](const fulcrum::server::Request& r, const fulcrum::server::Params&) {
            return fulcrum::server::json_response(200, {{"bytes", r.body.size()}});
        });
        router.set_body_limit("POST", "/api/upload/{name}", 1u << 20);
    });
    const std::string big = "\"" + std::string(512 * 1024, 'b') + "\"";  // 8 x body_limit, JSON
    const Reply up = call(f.port, http::verb::post, "/api/upload/x", big);
    REQUIRE(up.status == 200);
    CHECK(up.json_body().at("bytes") == big.size());
    const Reply other = call(f.port, http::verb::post, "/api/design", big);
    CHECK(other.status == 413);
    CHECK_THAT(other.json_body().at("error").get<std::string>(), Catch::Contains("65536"));
    const Reply over = call(f.port, http::verb::post, "/api/upload/x", "\"" + std::string(2u << 20, 'b') + "\"");
    CHECK(over.status == 413);
    CHECK_THAT(over.json_body().at("error").get<std::string>(), Catch::Contains("1048576"));
    // The same route under another method, or a target the router refuses, keeps body_limit.
    CHECK(call(f.port, http::verb::put, "/api/upload/x", big).status == 413);
    CHECK(call(f.port, http::verb::post, "api/upload/x", big).status == 413);
    CHECK(call(f.port, http::verb::post, "/api/upload/x", "{}").status == 200);
}

TEST_CASE("Server::stop() returns promptly with clients still connected", "[server]") {
    Fixture f;
    WsClient c;
    c.connect(f.port, "/ws/echo");
    net::io_context ioc;
    net::ip::tcp::socket idle(ioc);  // an HTTP keep-alive connection that never sends
    idle.connect(net::ip::tcp::endpoint(net::ip::make_address("127.0.0.1"), f.port));
    const auto t0 = std::chrono::steady_clock::now();
    f.server->stop();
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    CHECK(seconds < 1.0);
    CHECK_THROWS(c.read());  // the connection was closed
    f.server->stop();        // idempotent
}

TEST_CASE("curl, an independent client, gets /api/health", "[server]") {
    if (std::system("which curl > /dev/null 2>&1") != 0) {
        WARN("curl not installed: independent-client check skipped");
        return;
    }
    Fixture f;
    const std::string cmd = "curl -s --max-time 10 http://127.0.0.1:" + std::to_string(f.port) + "/api/health";
    FILE* p = ::popen(cmd.c_str(), "r");
    REQUIRE(p);
    std::string out;
    char buf[256];
    while (std::fgets(buf, sizeof buf, p)) out += buf;
    CHECK(::pclose(p) == 0);
    CHECK(json::parse(out) == json({{"status", "ok"}, {"version", "0.1.0"}}));
}

TEST_CASE("each request is logged once at its end, without its query string or headers", "[server][log]") {
    fulcrum::test::LogCapture log;
    {
        Fixture f;
        CHECK(get(f.port, "/api/health?token=sekrit-123", {{"Authorization", "Bearer sekrit-456"}}).status == 200);
        CHECK(call(f.port, http::verb::post, "/api/design", "{not json").status == 400);
    }
    log.stop();
    CHECK(log.count("http: GET /api/health 200") == 1);
    CHECK(log.count("http: POST /api/design 400") == 1);
    CHECK(log.count("sekrit") == 0);
    CHECK(log.count("[req ") >= 2);
    for (const auto& l : log.lines()) CHECK(std::count(l.begin(), l.end(), '\n') == 1);  // one line each
}
