#pragma once
// One HTTP connection: reads a request's header within header_timeout_s (a slow one is
// dropped), then its body within read_timeout_s (the route's body limit, Router::body_limit,
// else the context's; over it -> 413), hands
// each to the Router, writes the answer, keeps the connection alive when the client wants
// it; an upgrade request on /ws/... that the router accepts becomes a WebSocketSession.
// Every request runs under a catch-all: no input takes the server down.
// Each request gets an id (a counter of the process, from 1: log::Context::request, and
// Request::id for the router) and ends with one log line, info when answered:
//   info  [req 42] http: GET /api/runs 200 1234 bytes 3.2 ms
// warn when the client went away or a write failed, error when a streamed body failed
// midway. The path is logged without its query string, never a header.
#include <atomic>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/thread_pool.hpp>
#include <cstddef>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_map>

#include "server/router.hpp"
#include "server/shared_state.hpp"

namespace fulcrum::server {

// Open connections by client address, against Config::max_connections_per_client: one
// client (a slowloris attacker) cannot take every connection. Thread-safe.
class ClientConnections {
public:
    // Counts one more connection from `address` unless `limit` are open from it: false then.
    bool try_add(const std::string& address, std::size_t limit);
    void remove(const std::string& address);
    std::size_t count(const std::string& address) const;

private:
    mutable std::mutex mutex_;
    std::unordered_map<std::string, std::size_t> open_;
};

// One open connection, counted against Config::max_connections (and, with `clients`, against
// its address's share) while any holder lives: the HTTP session, then the WebSocket session
// it became.
class ConnectionSlot {
public:
    explicit ConnectionSlot(std::shared_ptr<std::atomic<std::size_t>> open,
                            std::shared_ptr<ClientConnections> clients = nullptr, std::string address = {})
        : open_(std::move(open)), clients_(std::move(clients)), address_(std::move(address)) {
        ++*open_;
    }
    ~ConnectionSlot() {
        --*open_;
        if (clients_) clients_->remove(address_);
    }
    ConnectionSlot(const ConnectionSlot&) = delete;
    ConnectionSlot& operator=(const ConnectionSlot&) = delete;

private:
    std::shared_ptr<std::atomic<std::size_t>> open_;
    std::shared_ptr<ClientConnections> clients_;  // the address was counted in it (try_add)
    std::string address_;
};

// What every session of one server shares; immutable once the server runs (the counters are
// atomics behind pointers).
struct ServerContext {
    std::shared_ptr<const Router> router;
    std::shared_ptr<SharedState> state;
    std::size_t body_limit = 1u << 20;          // bytes of request body (and WebSocket message)
    std::size_t ws_queue_bytes = 1u << 20;      // see Config::ws_queue_bytes
    std::size_t ws_max_queue_bytes = 4u << 20;  // see Config::ws_max_queue_bytes
    std::size_t header_timeout_s = 5;           // see Config::header_timeout_s
    std::size_t read_timeout_s = 30;            // a request's body, each write of an answer
    std::size_t max_connections = 512;
    std::size_t max_connections_per_client = 64;
    std::size_t max_queued_heavy = 64;
    boost::asio::thread_pool* workers = nullptr;  // heavy requests; nullptr: on the network thread
    std::shared_ptr<std::atomic<std::size_t>> connections = std::make_shared<std::atomic<std::size_t>>(0);
    std::shared_ptr<std::atomic<std::size_t>> heavy_pending = std::make_shared<std::atomic<std::size_t>>(0);
    std::shared_ptr<ClientConnections> clients = std::make_shared<ClientConnections>();
};

// The socket's executor should be a strand of its own (the listener accepts onto one).
void run_http_session(boost::asio::ip::tcp::socket socket, std::shared_ptr<const ServerContext> context,
                      std::shared_ptr<ConnectionSlot> slot);

}  // namespace fulcrum::server
