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
#include <boost/asio/ip/tcp.hpp>
#include <cstddef>
#include <memory>

#include "server/router.hpp"
#include "server/shared_state.hpp"

namespace fulcrum::server {

// What every session of one server shares; immutable once the server runs.
struct ServerContext {
    std::shared_ptr<const Router> router;
    std::shared_ptr<SharedState> state;
    std::size_t body_limit = 1u << 20;     // bytes of request body (and WebSocket message)
    std::size_t ws_queue_bytes = 1u << 20; // see Config::ws_queue_bytes
    std::size_t read_timeout_s = 30;
};

// The socket's executor should be a strand of its own (the listener accepts onto one).
void run_http_session(boost::asio::ip::tcp::socket socket, std::shared_ptr<const ServerContext> context);

}  // namespace fulcrum::server
