#pragma once
// The lab server: one io_context run by a small thread pool, a listener on host:port,
// HTTP sessions answering through a Router, WebSocket sessions joined to a SharedState.
// Logs through fulcrum::log (core/log): one line per request, warn/error for faults.
//
//   fulcrum::server::Server s({.host = "127.0.0.1", .port = 0});
//   s.router().add("GET", "/api/runs", ...);   // before start()
//   s.start();  s.port();  ...  s.stop();
//
// Beast-free header: only server.cpp and the session files include Boost.Beast.
#include <cstddef>
#include <memory>
#include <string>

#include "server/router.hpp"
#include "server/shared_state.hpp"

namespace fulcrum::server {

struct Config {
    std::string host = "127.0.0.1";
    unsigned short port = 8080;          // 0: an ephemeral port, see Server::port()
    std::string db_path = "./data/fulcrum.db";  // for the run store (not opened yet)
    std::string web_root;                // "" serves no static files
    std::string token;                   // required unless host is a loopback address
    std::size_t threads = 2;
    std::size_t body_limit = 1u << 20;   // 1 MiB of request body / WebSocket message
    // Bytes of samples frames that may wait for one WebSocket client before newer ones are
    // dropped for it: 1 MiB is about 4 s of a 1 kHz run, so a slow client stays near live.
    std::size_t ws_queue_bytes = 1u << 20;
};

class Server {
public:
    explicit Server(Config config);
    ~Server();  // stop()s
    Server(const Server&) = delete;
    Server& operator=(const Server&) = delete;

    // Binds and starts the threads. Throws std::runtime_error with a clear message when the
    // host is not loopback and no token is set, when the host is not an IP address or
    // "localhost", or when the bind fails (port in use, ...).
    void start();
    // Closes the listener and every connection and joins the threads; idempotent.
    void stop();

    unsigned short port() const;  // the bound port (after start())
    const Config& config() const;
    Router& router();              // add routes before start()
    SharedState& state();          // live WebSocket sessions by topic
    std::shared_ptr<SharedState> state_ptr();

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace fulcrum::server
