#pragma once
// A real `fulcrum serve` process (FULCRUM_CLI) on a fresh database in a temporary directory,
// driven by the Beast clients of http_client.hpp: what the hardening tests attack.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "support/child_process.hpp"
#include "support/http_client.hpp"

namespace fulcrum::test {

struct ServeFixture {
    // `args`: more arguments for `fulcrum serve` (--limit NAME=VALUE, --token-file ...).
    explicit ServeFixture(std::vector<std::string> args = {}, std::vector<std::string> env = {}, long max_files = 0,
                          std::string db_file = "")
        : db(db_file.empty() ? dir.path + "/fulcrum.db" : std::move(db_file)) {
        start(std::move(args), std::move(env), max_files);
    }
    void start(std::vector<std::string> args = {}, std::vector<std::string> env = {}, long max_files = 0) {
        std::vector<std::string> all{"serve", "--host", "127.0.0.1", "--port", "0", "--db", db, "--log-level", "info"};
        all.insert(all.end(), args.begin(), args.end());
        child = std::make_unique<Child>(all, dir.path, "serve" + std::to_string(++starts), env, max_files);
        port = child->wait_listening(std::chrono::seconds(20));
        if (port == 0) throw std::runtime_error("fulcrum serve did not start:\n" + child->out() + "\n" + child->err());
    }
    // SIGTERM and wait (a clean stop); true when it exited with 0.
    bool stop() {
        child->send_signal(SIGTERM);
        int status = 0;
        const bool exited = child->wait_exit(std::chrono::seconds(20), status);
        return exited && WIFEXITED(status) && WEXITSTATUS(status) == 0;
    }
    bool alive() {
        int status = 0;
        return !child->wait_exit(std::chrono::milliseconds(0), status);
    }
    std::string log() const { return child->out() + child->err(); }

    Reply post(const std::string& target, const nlohmann::json& body,
               const std::map<std::string, std::string>& h = {}) {
        return call(port, http::verb::post, target, body.dump(), h);
    }
    nlohmann::json run(std::int64_t id, const std::map<std::string, std::string>& h = {}) {
        return get(port, "/api/runs/" + std::to_string(id), h).json_body();
    }
    // Polls until the run is over with its metrics stored (or timeout_s passes); `h`: the
    // Authorization of a server with a token.
    nlohmann::json wait_final(std::int64_t id, double timeout_s = 60,
                              const std::map<std::string, std::string>& h = {}) {
        const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
        for (;;) {
            nlohmann::json r = run(id, h);
            const std::string s = r.value("status", "");
            if ((s != "running" && s != "queued" && !r["metrics"].is_null()) ||
                std::chrono::steady_clock::now() > until)
                return r;
            std::this_thread::sleep_for(std::chrono::milliseconds(20));
        }
    }

    TempDir dir;
    std::string db;
    std::unique_ptr<Child> child;
    unsigned short port = 0;
    int starts = 0;
};

inline double seconds_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// A bare TCP connection to 127.0.0.1:port (that sends nothing) from the client address
// `source` (another loopback address: a second client): its descriptor, or -1.
inline int open_raw_connection(unsigned short port, const char* source = nullptr) {
    const int fd = socket(AF_INET, SOCK_STREAM, 0);
    if (fd < 0) return -1;
    if (source) {
        sockaddr_in from{};
        from.sin_family = AF_INET;
        if (inet_pton(AF_INET, source, &from.sin_addr) != 1 ||
            bind(fd, reinterpret_cast<sockaddr*>(&from), sizeof from) != 0) {
            close(fd);
            return -1;
        }
    }
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(port);
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0) return fd;
    close(fd);
    return -1;
}

// Slowloris: up to `count` connections from `source` that each send a request header a byte
// at a time and never end it. step() sends the next byte on each and reopens (up to `count`)
// those the server closed or refused; the destructor closes them all.
class SlowHeaders {
public:
    SlowHeaders(unsigned short port, std::size_t count, const char* source = nullptr)
        : port_(port), source_(source), fds_(count, -1) {}
    ~SlowHeaders() {
        for (const int fd : fds_)
            if (fd >= 0) close(fd);
    }
    SlowHeaders(const SlowHeaders&) = delete;
    SlowHeaders& operator=(const SlowHeaders&) = delete;

    // Returns how many connections were open (none of them answered or closed) before it.
    std::size_t step() {
        std::size_t open = 0;
        for (int& fd : fds_) {
            if (fd >= 0 && !still_waiting(fd)) {
                close(fd);
                fd = -1;
                ++closed_;
            }
            if (fd >= 0) {
                ++open;
                if (send(fd, "a", 1, MSG_NOSIGNAL | MSG_DONTWAIT) != 1) {
                    close(fd);
                    fd = -1;
                    ++closed_;
                }
                continue;
            }
            fd = open_raw_connection(port_, source_);
            static const char kStart[] = "GET /api/health HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ";
            if (fd >= 0 && send(fd, kStart, sizeof kStart - 1, MSG_NOSIGNAL | MSG_DONTWAIT) < 0) {
                close(fd);
                fd = -1;
            }
        }
        return open;
    }
    std::size_t closed() const { return closed_; }  // by the server (or refused), since the start

private:
    // Nothing came back: no answer (a 503, a 408), no end of stream, no reset.
    static bool still_waiting(int fd) {
        char c;
        const ssize_t n = recv(fd, &c, 1, MSG_DONTWAIT | MSG_PEEK);
        return n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK);
    }

    unsigned short port_;
    const char* source_;
    std::vector<int> fds_;
    std::size_t closed_ = 0;
};

// A --token-file in `dir` holding `secret`, mode 0600 (fulcrum serve refuses one others may
// read, as ssh does a key); its path.
inline std::string write_token_file(const std::string& dir, const std::string& secret) {
    const std::string path = dir + "/token";
    {
        std::ofstream out(path);
        out << secret << "\n";
    }
    if (::chmod(path.c_str(), 0600) != 0) throw std::runtime_error("chmod 600 " + path + " failed");
    return path;
}

// Seesaw LQR1 (seed 000): `duration_s` long, real-time or fast, at dt_s.
inline nlohmann::json seesaw_run(double duration_s, bool realtime, double dt_s = 0.001) {
    return {{"plant", "seesaw"},
            {"duration_s", duration_s},
            {"dt_s", dt_s},
            {"x0", {-0.374, 0.212232037043, 0, 0}},
            {"controller", {{"method", "lqr"}, {"Q_diag", {2000, 6000, 0, 0}}, {"R", 10}}},
            {"actuator", {{"saturation_v", 6}}},
            {"realtime", realtime}};
}

}  // namespace fulcrum::test
