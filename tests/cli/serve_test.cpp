// `fulcrum serve` as a process: started, driven over HTTP, stopped by a signal, restarted on
// the same run store. cli_tests link neither Boost nor SQLite, so the HTTP client here is a
// few POSIX socket calls and the store is read back through a second server.
#include <catch2/catch.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/time.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cctype>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "support/child_process.hpp"

using Catch::Matchers::Contains;
using nlohmann::json;
using clock_type = std::chrono::steady_clock;
using fulcrum::test::Child;
using fulcrum::test::slurp;
using fulcrum::test::TempDir;

namespace {

struct HttpResponse {
    int status = 0;  // 0: no answer (connection refused, timeout, garbage)
    std::string headers;
    std::string body;       // de-chunked when the answer was chunked
    bool complete = false;  // Content-Length bytes, the last chunk, or (no length) EOF, all there
    json body_json() const {
        json j = json::parse(body, nullptr, false);
        return j.is_discarded() ? json() : j;
    }
};

// A chunked body (RFC 9112 7.1): "<hex size>[;ext]\r\n<data>\r\n" ... "0\r\n\r\n". Appends the
// data to `out`; true when the last chunk was there.
bool dechunk(const std::string& in, std::string& out) {
    std::size_t pos = 0;
    for (;;) {
        const auto eol = in.find("\r\n", pos);
        if (eol == std::string::npos) return false;
        char* end = nullptr;
        const unsigned long long size = std::strtoull(in.c_str() + pos, &end, 16);
        if (end == in.c_str() + pos) return false;  // no hex digits
        pos = eol + 2;
        if (size == 0) return true;  // trailers, if any, are not needed here
        if (pos + size + 2 > in.size() || in.compare(pos + size, 2, "\r\n") != 0) return false;
        out.append(in, pos, size);
        pos += size + 2;
    }
}

// One HTTP/1.1 request with "Connection: close" to 127.0.0.1:port; reads to EOF.
HttpResponse http(unsigned short port, const std::string& method, const std::string& target,
                  const std::string& body = "", const std::string& extra_headers = "") {
    HttpResponse res;
    const int fd = socket(AF_INET, SOCK_STREAM, 0);
    if (fd < 0) return res;
    timeval tv{5, 0};
    setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(port);
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
        close(fd);
        return res;
    }
    std::string req = method + " " + target + " HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(port) +
                      "\r\nConnection: close\r\n" + extra_headers;
    if (!body.empty() || method == "POST")
        req += "Content-Type: application/json\r\nContent-Length: " + std::to_string(body.size()) + "\r\n";
    req += "\r\n" + body;
    for (std::size_t sent = 0; sent < req.size();) {
        const ssize_t n = send(fd, req.data() + sent, req.size() - sent, MSG_NOSIGNAL);
        if (n <= 0) {
            close(fd);
            return res;
        }
        sent += static_cast<std::size_t>(n);
    }
    std::string raw;
    char buf[16384];
    for (;;) {
        const ssize_t n = recv(fd, buf, sizeof buf, 0);
        if (n <= 0) break;  // EOF, or the 5 s timeout
        raw.append(buf, static_cast<std::size_t>(n));
    }
    close(fd);
    const auto head_end = raw.find("\r\n\r\n");
    if (raw.compare(0, 9, "HTTP/1.1 ") != 0 || head_end == std::string::npos) return res;
    res.status = std::atoi(raw.c_str() + 9);
    res.headers = raw.substr(0, head_end);
    std::string lower_headers = res.headers;
    for (auto& ch : lower_headers) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
    std::string rest = raw.substr(head_end + 4);
    if (lower_headers.find("\r\ntransfer-encoding: chunked") != std::string::npos) {
        res.complete = dechunk(rest, res.body);
    } else if (const auto cl = lower_headers.find("\r\ncontent-length:"); cl != std::string::npos) {
        const auto length = std::strtoull(lower_headers.c_str() + cl + 17, nullptr, 10);
        res.complete = rest.size() == length;
        res.body = std::move(rest);
    } else {
        res.complete = true;  // delimited by the end of the connection
        res.body = std::move(rest);
    }
    return res;
}

// Polls GET /api/health until it answers 200 (or `timeout` passes).
bool wait_healthy(unsigned short port, std::chrono::milliseconds timeout) {
    const auto deadline = clock_type::now() + timeout;
    while (clock_type::now() < deadline) {
        const HttpResponse r = http(port, "GET", "/api/health");
        if (r.status == 200 && r.body_json().value("status", "") == "ok") return true;
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
}

std::string describe_exit(int status) {
    if (WIFEXITED(status)) return "exit " + std::to_string(WEXITSTATUS(status));
    if (WIFSIGNALED(status)) return "killed by signal " + std::to_string(WTERMSIG(status));
    return "status " + std::to_string(status);
}

std::size_t count_lines(const std::string& text) {
    std::size_t n = 0;
    for (char c : text)
        if (c == '\n') ++n;
    if (!text.empty() && text.back() != '\n') ++n;
    return n;
}

// The 20 s LQR1 seesaw run of docs and benches, real-time.
json realtime_seesaw_run() {
    return json::parse(R"({"plant":"seesaw","duration_s":20,"dt_s":0.001,
                           "x0":[-0.374,0.212232037043,0,0],
                           "controller":{"method":"lqr","Q_diag":[2000,6000,0,0],"R":10},
                           "actuator":{"saturation_v":6},"realtime":true})");
}

}  // namespace

TEST_CASE("fulcrum serve stops cleanly on SIGTERM, a running realtime run is stored as stopped", "[cli][serve]") {
    const TempDir dir;
    const std::string db = dir.path + "/runs.db";
    std::int64_t id = 0;

    {
        Child srv({"serve", "--host", "127.0.0.1", "--port", "0", "--db", db}, dir.path, "first");
        const unsigned short port = srv.wait_listening(std::chrono::seconds(10));
        INFO("stdout: " << srv.out() << "\nstderr: " << srv.err());
        REQUIRE(port != 0);
        REQUIRE(wait_healthy(port, std::chrono::seconds(5)));

        const HttpResponse created = http(port, "POST", "/api/runs", realtime_seesaw_run().dump());
        INFO("POST /api/runs -> " << created.status << " " << created.body);
        REQUIRE(created.status == 201);
        const json c = created.body_json();
        REQUIRE(c.contains("id"));
        id = c["id"].get<std::int64_t>();
        CHECK(c.value("status", "") == "running");
        CHECK(c.value("realtime", false) == true);

        std::this_thread::sleep_for(std::chrono::seconds(1));
        // Still running one second into its 20 s: the signal below lands mid-run.
        const HttpResponse mid = http(port, "GET", "/api/runs/" + std::to_string(id));
        INFO("GET /api/runs/" << id << " before the signal -> " << mid.status << " " << mid.body);
        REQUIRE(mid.status == 200);
        REQUIRE(mid.body_json().value("status", "") == "running");

        const auto t_signal = clock_type::now();
        srv.send_signal(SIGTERM);
        int status = 0;
        const bool exited = srv.wait_exit(std::chrono::seconds(5), status);
        const auto took_ms =
            std::chrono::duration_cast<std::chrono::milliseconds>(clock_type::now() - t_signal).count();
        INFO("after SIGTERM: " << (exited ? describe_exit(status) : "still running") << " after " << took_ms
                               << " ms\nstdout: " << srv.out() << "\nstderr: " << srv.err());
        REQUIRE(exited);
        CHECK(WIFEXITED(status));
        CHECK(WEXITSTATUS(status) == 0);
        CHECK_THAT(srv.out(), Contains("signal 15, stopping"));
        CHECK_THAT(srv.out(), Contains("fulcrum serve: stopped"));
    }

    // A second server on the same store: the run must be `stopped` (stored by the first
    // server's clean shutdown), not `interrupted` (what recovery makes of a run left running).
    Child srv({"serve", "--host", "127.0.0.1", "--port", "0", "--db", db}, dir.path, "second");
    const unsigned short port = srv.wait_listening(std::chrono::seconds(10));
    INFO("second server stdout: " << srv.out() << "\nstderr: " << srv.err());
    REQUIRE(port != 0);
    REQUIRE(wait_healthy(port, std::chrono::seconds(5)));

    const HttpResponse got = http(port, "GET", "/api/runs/" + std::to_string(id));
    REQUIRE(got.status == 200);
    const json run = got.body_json();
    INFO("GET /api/runs/" << id << " -> " << run.dump());
    REQUIRE(run.is_object());
    CHECK(run.value("status", "") == "stopped");
    CHECK_FALSE(run.contains("error"));
    REQUIRE(run["samples"].is_number_integer());
    const auto samples = run["samples"].get<std::int64_t>();
    CHECK(samples > 500);    // ran for about a second at 1 kHz
    CHECK(samples < 20001);  // and not to the end
    CHECK(run.contains("started"));
    CHECK(run.contains("finished"));
    CHECK(run["K"].is_array());
    REQUIRE(run["metrics"].is_object());
    CHECK(run["metrics"].value("signal", "") == "theta");
    REQUIRE(run["timing"].is_object());
    CHECK(run["timing"].value("realtime", false) == true);
    CHECK(run["timing"].value("samples", std::int64_t{-1}) == samples);

    // The list agrees, and nothing is left running or interrupted.
    const HttpResponse list = http(port, "GET", "/api/runs");
    REQUIRE(list.status == 200);
    const json l = list.body_json();
    INFO("GET /api/runs -> " << l.dump());
    REQUIRE(l["runs"].is_array());
    REQUIRE(l["runs"].size() == 1);
    CHECK(l["runs"][0].value("status", "") == "stopped");
    CHECK(l["runs"][0].value("samples", std::int64_t{-1}) == samples);

    const HttpResponse csv = http(port, "GET", "/api/runs/" + std::to_string(id) + "/samples.csv");
    INFO("samples.csv headers: " << csv.headers);
    REQUIRE(csv.status == 200);
    CHECK(csv.complete);
    CHECK_THAT(csv.headers, Contains("text/csv"));
    CHECK(count_lines(csv.body) == static_cast<std::size_t>(samples) + 1);  // header + one line a sample
    CHECK(csv.body.compare(0, 4, "t_s,") == 0);                             // the time column with its unit

    srv.send_signal(SIGINT);
    int status = 0;
    const bool exited = srv.wait_exit(std::chrono::seconds(5), status);
    INFO("after SIGINT: " << (exited ? describe_exit(status) : "still running") << "\nstdout: " << srv.out());
    REQUIRE(exited);
    CHECK(WIFEXITED(status));
    CHECK(WEXITSTATUS(status) == 0);
    CHECK_THAT(srv.out(), Contains("signal 2, stopping"));
    CHECK_THAT(srv.out(), Contains("fulcrum serve: stopped"));
}

TEST_CASE("fulcrum serve refuses a non-loopback host without --token", "[cli][serve]") {
    const TempDir dir;
    const std::string db = dir.path + "/runs.db";

    SECTION("--host 0.0.0.0 without --token exits 2 with an error naming the token") {
        Child srv({"serve", "--host", "0.0.0.0", "--port", "0", "--db", db}, dir.path, "open");
        int status = 0;
        const bool exited = srv.wait_exit(std::chrono::seconds(5), status);
        INFO((exited ? describe_exit(status) : "still running")
             << "\nstdout: " << srv.out() << "\nstderr: " << srv.err());
        REQUIRE(exited);
        REQUIRE(WIFEXITED(status));
        CHECK(WEXITSTATUS(status) == 2);
        // The error is the CLI's JSON error object on stdout.
        const json e = json::parse(srv.out(), nullptr, false);
        REQUIRE(e.is_object());
        CHECK(e.value("kind", "") == "serve");
        const std::string message = e.value("error", "");
        CHECK_THAT(message, Contains("without a token"));
        CHECK_THAT(message, Contains("--token"));
        CHECK_THAT(message, Contains("0.0.0.0"));
        CHECK_THAT(srv.out(), !Contains("listening on"));
    }

    SECTION("--host 0.0.0.0 with --token starts, and /api wants the bearer token") {
        Child srv({"serve", "--host", "0.0.0.0", "--port", "0", "--db", db, "--token", "s3cret"}, dir.path, "tok");
        const unsigned short port = srv.wait_listening(std::chrono::seconds(10));
        INFO("stdout: " << srv.out() << "\nstderr: " << srv.err());
        REQUIRE(port != 0);
        CHECK_THAT(srv.out(), Contains("(bearer token required)"));
        // 0.0.0.0 answers on loopback too.
        HttpResponse r;
        const auto deadline = clock_type::now() + std::chrono::seconds(5);
        do {
            r = http(port, "GET", "/api/health", "", "Authorization: Bearer s3cret\r\n");
            if (r.status == 200) break;
            std::this_thread::sleep_for(std::chrono::milliseconds(20));
        } while (clock_type::now() < deadline);
        CHECK(r.status == 200);
        CHECK(http(port, "GET", "/api/runs").status == 401);
        CHECK(http(port, "GET", "/api/runs", "", "Authorization: Bearer wrong\r\n").status == 401);
        CHECK(http(port, "GET", "/api/runs", "", "Authorization: Bearer s3cret\r\n").status == 200);

        srv.send_signal(SIGTERM);
        int status = 0;
        REQUIRE(srv.wait_exit(std::chrono::seconds(5), status));
        CHECK(WIFEXITED(status));
        CHECK(WEXITSTATUS(status) == 0);
    }
}

TEST_CASE("a second fulcrum serve on the same database is refused and leaves the first one's runs alone",
          "[cli][serve]") {
    const TempDir dir;
    const std::string db = dir.path + "/runs.db";
    Child first({"serve", "--host", "127.0.0.1", "--port", "0", "--db", db}, dir.path, "first");
    const unsigned short port = first.wait_listening(std::chrono::seconds(10));
    REQUIRE(port != 0);
    REQUIRE(wait_healthy(port, std::chrono::seconds(5)));
    const HttpResponse created = http(port, "POST", "/api/runs", realtime_seesaw_run().dump());
    REQUIRE(created.status == 201);
    const std::int64_t id = created.body_json()["id"].get<std::int64_t>();

    Child second({"serve", "--host", "127.0.0.1", "--port", "0", "--db", db}, dir.path, "second");
    int status = 0;
    const bool exited = second.wait_exit(std::chrono::seconds(5), status);
    INFO((exited ? describe_exit(status) : "still running") << "\nstdout: " << second.out());
    REQUIRE(exited);
    REQUIRE(WIFEXITED(status));
    CHECK(WEXITSTATUS(status) == 2);
    const json e = json::parse(second.out(), nullptr, false);
    REQUIRE(e.is_object());
    CHECK_THAT(e.value("error", ""), Contains("in use by process"));
    CHECK_THAT(second.out(), !Contains("listening on"));
    // The first server's run is still running, not marked interrupted.
    const HttpResponse run = http(port, "GET", "/api/runs/" + std::to_string(id));
    REQUIRE(run.status == 200);
    CHECK(run.body_json().value("status", "") == "running");
}

TEST_CASE("a second fulcrum serve on another name of the same database file is refused too, a file: URI as such",
          "[cli][serve][lock]") {
    const TempDir dir;
    const std::string db = dir.path + "/a.db";
    Child first({"serve", "--host", "127.0.0.1", "--port", "0", "--db", db}, dir.path, "first");
    const unsigned short port = first.wait_listening(std::chrono::seconds(10));
    REQUIRE(port != 0);
    REQUIRE(wait_healthy(port, std::chrono::seconds(5)));
    json spec = realtime_seesaw_run();
    spec["duration_s"] = 120;  // alive through every attempt below, however slow the machine
    const HttpResponse created = http(port, "POST", "/api/runs", spec.dump());
    REQUIRE(created.status == 201);
    const std::int64_t id = created.body_json()["id"].get<std::int64_t>();

    std::filesystem::create_directory(dir.path + "/elsewhere");
    std::filesystem::create_symlink(db, dir.path + "/elsewhere/sym.db");
    std::filesystem::create_hard_link(db, dir.path + "/elsewhere/hard.db");
    struct Attempt {
        std::string db, cwd, expected;
    };
    const std::string holder = "in use by process " + std::to_string(first.pid());
    const std::vector<Attempt> attempts{
        {dir.path + "/elsewhere/sym.db", dir.path, holder},
        {dir.path + "/elsewhere/hard.db", dir.path, holder},
        {"./a.db", dir.path, holder},
        {"../a.db", dir.path + "/elsewhere", holder},
        {"sym.db", dir.path + "/elsewhere", holder},
        {"file:" + db, dir.path, "is a file: URI"},
        {"file:a.db?mode=rwc&nolock=1", dir.path, "is a file: URI"},
    };
    int n = 0;
    for (const Attempt& a : attempts) {
        INFO("--db " << a.db << " from " << a.cwd);
        // Child runs in this process's folder: the fork takes the attempt's, then it is put back.
        const std::filesystem::path here = std::filesystem::current_path();
        std::filesystem::current_path(a.cwd);
        Child second({"serve", "--host", "127.0.0.1", "--port", "0", "--db", a.db}, a.cwd,
                     "second" + std::to_string(++n));
        std::filesystem::current_path(here);
        int status = 0;
        const bool exited = second.wait_exit(std::chrono::seconds(10), status);
        INFO((exited ? describe_exit(status) : "still running")
             << "\nstdout: " << second.out() << "\nthe first server's log: " << first.err());
        REQUIRE(exited);
        REQUIRE(WIFEXITED(status));
        CHECK(WEXITSTATUS(status) == 2);
        const json e = json::parse(second.out(), nullptr, false);
        REQUIRE(e.is_object());
        CHECK_THAT(e.value("error", ""), Contains(a.expected));
        CHECK_THAT(e.value("error", ""), Contains("--db"));
        CHECK_THAT(second.out(), !Contains("listening on"));
    }
    // The first server's run is still running, not marked interrupted.
    const HttpResponse run = http(port, "GET", "/api/runs/" + std::to_string(id));
    REQUIRE(run.status == 200);
    CHECK(run.body_json().value("status", "") == "running");
    // No file was made under a URI's spelling of the name.
    CHECK_FALSE(std::filesystem::exists(dir.path + "/file:a.db?mode=rwc&nolock=1"));
}

TEST_CASE("fulcrum serve refuses a --token-file that group or others may read, as ssh does a key",
          "[cli][serve][token]") {
    const TempDir dir;
    const std::string token = dir.path + "/token";
    { std::ofstream(token) << "s3cret-in-a-file\n"; }
    int n = 0;
    for (const mode_t mode : {0644, 0640, 0604, 0620, 0700 | 0004}) {
        REQUIRE(::chmod(token.c_str(), mode) == 0);
        char octal[8];
        std::snprintf(octal, sizeof octal, "%04o", static_cast<unsigned>(mode));
        INFO("mode " << octal);
        Child srv({"serve", "--host", "127.0.0.1", "--port", "0", "--db", dir.path + "/runs.db", "--token-file", token},
                  dir.path, "open" + std::to_string(++n));
        int status = 0;
        const bool exited = srv.wait_exit(std::chrono::seconds(10), status);
        INFO((exited ? describe_exit(status) : "still running") << "\nstdout: " << srv.out());
        REQUIRE(exited);
        CHECK(WIFEXITED(status));
        CHECK(WEXITSTATUS(status) == 2);
        const json e = json::parse(srv.out(), nullptr, false);
        REQUIRE(e.is_object());
        CHECK(e.value("field", "") == "--token-file");
        CHECK_THAT(e.value("error", ""),
                   Contains("by group/others (mode " + std::string(octal) + "); chmod 600 " + token));
        CHECK_THAT(srv.out(), !Contains("s3cret"));
    }
    // A directory (of mode 0700) is not a token file either.
    std::filesystem::create_directory(dir.path + "/token.d");
    REQUIRE(::chmod((dir.path + "/token.d").c_str(), 0700) == 0);
    {
        Child srv({"serve", "--host", "127.0.0.1", "--port", "0", "--db", dir.path + "/runs.db", "--token-file",
                   dir.path + "/token.d"},
                  dir.path, "dir");
        int status = 0;
        REQUIRE(srv.wait_exit(std::chrono::seconds(10), status));
        CHECK(WEXITSTATUS(status) == 2);
        CHECK_THAT(srv.out(), Contains("is not a regular file"));
    }
    // chmod 600, as the message says: the server starts and wants the token. But not while the
    // file belongs to another user (neither this one nor root), who could rewrite it.
    REQUIRE(::chmod(token.c_str(), 0600) == 0);
    const uid_t other = ::geteuid() == 65534 ? 65533 : 65534;
    if (::geteuid() == 0) {  // only root can give a file away
        REQUIRE(::chown(token.c_str(), other, static_cast<gid_t>(-1)) == 0);
        Child srv({"serve", "--host", "127.0.0.1", "--port", "0", "--db", dir.path + "/runs.db", "--token-file", token},
                  dir.path, "owner");
        int status = 0;
        REQUIRE(srv.wait_exit(std::chrono::seconds(10), status));
        CHECK(WEXITSTATUS(status) == 2);
        CHECK_THAT(srv.out(), Contains("belongs to another user (uid " + std::to_string(other) + ")"));
        REQUIRE(::chown(token.c_str(), 0, static_cast<gid_t>(-1)) == 0);
    }
    Child srv({"serve", "--host", "127.0.0.1", "--port", "0", "--db", dir.path + "/runs.db", "--token-file", token},
              dir.path, "private");
    const unsigned short port = srv.wait_listening(std::chrono::seconds(10));
    INFO("stdout: " << srv.out());
    REQUIRE(port != 0);
    CHECK(http(port, "GET", "/api/runs").status == 401);
    CHECK(http(port, "GET", "/api/runs", "", "Authorization: Bearer s3cret-in-a-file\r\n").status == 200);
}
