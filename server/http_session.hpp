#pragma once
// One HTTP connection: reads requests (body limit from the context; over it -> 413), hands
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

#include "server/router.hpp"
#include "server/shared_state.hpp"

namespace fulcrum::server {

// One open connection, counted against Config::max_connections while any holder lives: the
// HTTP session, then the WebSocket session it became.
class ConnectionSlot {
public:
    explicit ConnectionSlot(std::shared_ptr<std::atomic<std::size_t>> open) : open_(std::move(open)) { ++*open_; }
    ~ConnectionSlot() { --*open_; }
    ConnectionSlot(const ConnectionSlot&) = delete;
    ConnectionSlot& operator=(const ConnectionSlot&) = delete;

private:
    std::shared_ptr<std::atomic<std::size_t>> open_;
};

// What every session of one server shares; immutable once the server runs (the counters are
// atomics behind pointers).
struct ServerContext {
    std::shared_ptr<const Router> router;
    std::shared_ptr<SharedState> state;
    std::size_t body_limit = 1u << 20;     // bytes of request body (and WebSocket message)
    std::size_t ws_queue_bytes = 1u << 20; // see Config::ws_queue_bytes
    std::size_t read_timeout_s = 30;
    std::size_t max_connections = 512;
    std::size_t max_queued_heavy = 64;
    boost::asio::thread_pool* workers = nullptr;  // heavy requests; nullptr: on the network thread
    std::shared_ptr<std::atomic<std::size_t>> connections = std::make_shared<std::atomic<std::size_t>>(0);
    std::shared_ptr<std::atomic<std::size_t>> heavy_pending = std::make_shared<std::atomic<std::size_t>>(0);
};

// The socket's executor should be a strand of its own (the listener accepts onto one).
void run_http_session(boost::asio::ip::tcp::socket socket, std::shared_ptr<const ServerContext> context,
                      std::shared_ptr<ConnectionSlot> slot);

}  // namespace fulcrum::server
