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
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "server/router.hpp"
#include "server/server.hpp"
#include "spec/design.hpp"
#include "support/seed_values.hpp"

namespace {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace net = boost::asio;
namespace fs = std::filesystem;
using nlohmann::json;
using fulcrum::server::Config;
using fulcrum::server::Server;

struct Reply {
    int status = 0;
    std::string body;
    std::map<std::string, std::string> headers;
    json json_body() const { return json::parse(body); }
    std::string header(const std::string& name) const {
        const auto it = headers.find(name);
        return it == headers.end() ? std::string() : it->second;
    }
};

Reply call(unsigned short port, http::verb method, const std::string& target, const std::string& body = "",
           const std::map<std::string, std::string>& headers = {}) {
    net::io_context ioc;
    beast::tcp_stream stream(ioc);
    stream.connect(net::ip::tcp::endpoint(net::ip::make_address("127.0.0.1"), port));
    stream.expires_after(std::chrono::seconds(20));
    http::request<http::string_body> req{method, target, 11};
    req.set(http::field::host, "127.0.0.1");
    for (const auto& [k, v] : headers) req.set(k, v);
    if (!body.empty() || method == http::verb::post) {
        req.set(http::field::content_type, "application/json");
        req.body() = body;
        req.prepare_payload();
    }
    http::write(stream, req);
    beast::flat_buffer buffer;
    http::response_parser<http::string_body> parser;
    parser.body_limit(64u << 20);
    http::read(stream, buffer, parser);
    const auto& res = parser.get();
    Reply r;
    r.status = static_cast<int>(res.result_int());
    r.body = res.body();
    for (const auto& f : res) r.headers[std::string(f.name_string())] = std::string(f.value());
    beast::error_code ignored;
    stream.socket().shutdown(net::ip::tcp::socket::shutdown_both, ignored);
    return r;
}

Reply get(unsigned short port, const std::string& target, const std::map<std::string, std::string>& headers = {}) {
    return call(port, http::verb::get, target, "", headers);
}

// An upgrade request by hand, to see the refusal's status and JSON body.
Reply upgrade(unsigned short port, const std::string& target, std::map<std::string, std::string> headers = {}) {
    headers["Connection"] = "Upgrade";
    headers["Upgrade"] = "websocket";
    headers["Sec-WebSocket-Version"] = "13";
    headers["Sec-WebSocket-Key"] = "dGhlIHNhbXBsZSBub25jZQ==";
    return call(port, http::verb::get, target, "", headers);
}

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

struct Fixture {
    Fixture(std::string token = "") {
        base = make_web_root();
        Config c;
        c.host = "127.0.0.1";
        c.port = 0;
        c.web_root = (base / "web").string();
        c.token = std::move(token);
        server = std::make_unique<Server>(c);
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

struct WsClient {
    net::io_context ioc;
    websocket::stream<beast::tcp_stream> ws{ioc};
    beast::flat_buffer buffer;

    // Throws beast::system_error when the handshake is refused.
    void connect(unsigned short port, const std::string& target, const std::string& origin = "") {
        beast::get_lowest_layer(ws).connect(net::ip::tcp::endpoint(net::ip::make_address("127.0.0.1"), port));
        beast::get_lowest_layer(ws).expires_after(std::chrono::seconds(20));
        ws.set_option(websocket::stream_base::decorator([origin](websocket::request_type& req) {
            if (!origin.empty()) req.set(http::field::origin, origin);
        }));
        ws.handshake("127.0.0.1:" + std::to_string(port), target);
    }
    std::string read() {
        buffer.consume(buffer.size());
        ws.read(buffer);
        return beast::buffers_to_string(buffer.data());
    }
    void write(const std::string& text) {
        ws.text(true);
        ws.write(net::buffer(text));
    }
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
    CHECK(r.json_body() == json({{"status", "ok"}, {"version", "0.1.0"}}));
}

TEST_CASE("GET /api/plants lists the three rigs, one plant adds its linearization", "[server]") {
    Fixture f;
    const json list = get(f.port, "/api/plants").json_body();
    REQUIRE(list.is_array());
    REQUIRE(list.size() == 3);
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
    CHECK(fulcrum::test::rel_error(fulcrum::test::to_matrix(up.at("A")), fulcrum::test::to_matrix(seed.at("A"))) < 1e-9);
    CHECK(fulcrum::test::rel_error(fulcrum::test::to_matrix(up.at("B")), fulcrum::test::to_matrix(seed.at("B"))) < 1e-9);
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

TEST_CASE("POST /api/plants/{id}/model linearizes with edited parameters, a bad one is a 400 naming it",
          "[server]") {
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
    const json d = fulcrum::spec::design({{"plant", "seesaw"}, {"params", {{"m_c", 0.8}}}, {"Q_diag", {1, 1, 0, 0}}, {"R", 1}});
    CHECK(lin.at("A") == d.at("linearization").at("A"));
    CHECK(lin.at("B") == d.at("linearization").at("B"));
    const Reply bad = call(f.port, http::verb::post, "/api/plants/seesaw/model", R"({"params": {"m_x": 1}})");
    CHECK(bad.status == 400);
    CHECK(bad.json_body().at("field") == "params.m_x");
    CHECK(call(f.port, http::verb::post, "/api/plants/seesaw/model", R"({"plant": "qube"})").status == 400);
    CHECK(call(f.port, http::verb::post, "/api/plants/nope/model", "{}").status == 404);
}

TEST_CASE("POST /api/design answers exactly spec::design, a bad Q is a 400 naming Q_diag", "[server]") {
    Fixture f;
    const json request = lqr1_request();
    const Reply r = call(f.port, http::verb::post, "/api/design", request.dump());
    REQUIRE(r.status == 200);
    CHECK(r.json_body() == fulcrum::spec::design(request));
    const auto& seed = fulcrum::test::seed_values().at("seesaw").at("lqr").at(0);
    CHECK(fulcrum::test::rel_error(fulcrum::test::to_matrix(r.json_body().at("K")), fulcrum::test::to_matrix(seed.at("K"))) < 1e-6);

    json bad = request;
    bad["Q_diag"] = {2000, -6000, 0, 0};
    const Reply e = call(f.port, http::verb::post, "/api/design", bad.dump());
    CHECK(e.status == 400);
    const json err = e.json_body();
    CHECK(err.at("field") == "Q_diag");
    CHECK(err.contains("error"));
    CHECK(err.contains("kind"));

    const Reply short_q = call(f.port, http::verb::post, "/api/design", json({{"model", request["model"]}, {"Q_diag", {1, 2}}, {"R", 1}}).dump());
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
    router.add("GET", "/api/boom", [](const fulcrum::server::Request&, const fulcrum::server::Params&)
                                       -> fulcrum::server::Response { throw std::logic_error("boom"); });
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
    for (const char* target : {"/../secret.txt", "/js/../../secret.txt", "/%2e%2e/secret.txt", "/%2E%2E%2fsecret.txt",
                               "/js/%2e%2e/%2e%2e/secret.txt", "//etc/passwd", "/link.txt", "/missing.html",
                               "/%zz", "/js/app.js%00.html"}) {
        INFO(target);
        const Reply r = get(f.port, target);
        CHECK(r.status == 404);
        CHECK(r.body.find("top secret") == std::string::npos);
        CHECK(r.json_body().contains("error"));
    }
    CHECK(call(f.port, http::verb::post, "/index.html", "{}").status == 405);
}

TEST_CASE("/ws/echo round trips with several concurrent clients, shared_state reaches them by topic", "[server]") {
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

// ---- the runs API (server/lab): a real server with a real SQLite file ----

#include <csignal>
#include <sys/wait.h>

#include "server/lab.hpp"
#include "spec/simulate.hpp"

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
            if ((s != "running" && s != "queued" && !r["metrics"].is_null()) || std::chrono::steady_clock::now() > until)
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
    return {{"plant", "seesaw"}, {"duration_s", duration}, {"dt_s", 0.001}, {"x0", s["initial_state"]},
            {"controller", {{"method", "lqr"}, {"Q_diag", {2000, 6000, 0, 0}}, {"R", 10}}},
            {"actuator", {{"saturation_v", 6}}}, {"realtime", realtime}, {"name", "LQR1 via the API"}};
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
    const auto direct = fulcrum::spec::simulate(spec);
    CHECK(run.at("metrics") == direct.result.at("metrics"));
    const Reply csv = get(f.port, "/api/runs/" + std::to_string(id) + "/samples.csv");
    REQUIRE(csv.status == 200);
    CHECK_THAT(csv.header("Content-Disposition"), Catch::Matchers::Contains("attachment"));
    CHECK(std::count(csv.body.begin(), csv.body.end(), '\n') == 20002);  // header + 20,001 rows
    std::ostringstream expected;
    fulcrum::spec::write_csv(direct, expected);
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
    fulcrum::spec::write_csv(fulcrum::spec::simulate(spec), expected_out);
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
        req.set(http::field::host, "127.0.0.1");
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
    WARN("20 s realtime run: lateness p50 " << run["timing"]["lateness_p50_us"] << " us, p99 "
                                            << run["timing"]["lateness_p99_us"] << " us, max "
                                            << run["timing"]["lateness_max_us"] << " us, overruns "
                                            << run["timing"]["overruns"] << ", frames to the first client "
                                            << a.frames);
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
        const json runs = get(s.port(), "/api/runs").json_body().at("runs");
        REQUIRE(runs.size() == 2);
        const json killed = runs.at(0);
        CHECK(killed.at("status") == "interrupted");
        const int kept = killed.at("samples");
        CHECK(kept > 1900);   // about 2.5 s at 1 kHz were written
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
