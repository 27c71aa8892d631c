#pragma once
// One WebSocket client. The interface is Beast-free so SharedState (and whoever streams
// runs) can queue frames without the Beast headers; the implementation, in
// websocket_session.cpp, keeps a per-session write queue on the session's strand and writes
// one frame at a time from it.
//
// A slow client loses frames, not the run and not the others: once more than
// WebSocketLimits::queue_bytes are waiting for it (the kernel's send buffer for the socket is
// held at 256 KiB, so the queue, not the kernel, decides), new `samples` frames are dropped (counted per session and,
// through SharedState::note_dropped, per topic). Before the next frame it does get, it receives
//   {"type": "dropped", "frames": k, "rows": r, "resume_index": i, "total_frames": K}
// so it knows rows are missing up to i. `message` and `done` frames are never dropped; a
// client that lets WebSocketLimits::max_queue_bytes (or kMaxQueue frames) of them pile up is
// closed, with a warn line: a client that sends and never reads its answers costs the server
// that much memory at most. After `done` the session closes.
//
// Log lines carry the id of the upgrade request: info when the handshake is done and when
// the session ends (why, frames sent, samples frames dropped, how long), warn instead when
// it ends by a fault (write failed, connection lost, too slow a reader) and for a replay or
// on_text handler that threw; the first drop of a session is one info line.
#include <boost/asio/ip/tcp.hpp>
#include <cstddef>
#include <memory>
#include <string>

#include "server/router.hpp"

namespace fulcrum::server {

class SharedState;

class WebSocketSession {
public:
    static constexpr std::size_t kMaxQueue = 4096;  // frames, of any kind

    virtual ~WebSocketSession() = default;
    // Thread-safe: queues a text frame (posted to the session's strand).
    virtual void send(Frame frame) = 0;
    // Thread-safe: sends a close frame after the queued ones.
    virtual void close() = 0;
};

// Takes over a socket whose HTTP upgrade request `upgrade` the router accepted: completes
// the handshake, joins route.topic in `state`, replays with route.replay, runs route.on_text
// for each text frame.
struct WebSocketLimits {
    std::size_t message_bytes = 1u << 20;    // largest frame read from the client
    std::size_t queue_bytes = 1u << 20;      // samples frames waiting before new ones are dropped
    std::size_t max_queue_bytes = 4u << 20;  // frames of any kind waiting; past it the client is closed
};
// `slot` counts the connection while the session lives (server/http_session.hpp).
class ConnectionSlot;
void run_websocket_session(boost::asio::ip::tcp::socket socket, const Request& upgrade, WebSocketRoute route,
                           std::shared_ptr<SharedState> state, WebSocketLimits limits,
                           std::shared_ptr<ConnectionSlot> slot = nullptr);

}  // namespace fulcrum::server
