#pragma once
// The live WebSocket sessions of one server, by topic ("run:<id>" for a run's
// sample stream). Sessions join when their handshake completes and leave from their
// destructor. send() copies the topic's session list under the mutex and queues the
// message on each session outside it; each session writes from its own queue on its own
// strand, so a slow client never holds up the others or the sender.
#include <cstddef>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_map>
#include <vector>

#include "server/router.hpp"

namespace fulcrum::server {

class WebSocketSession;

class SharedState {
public:
    void join(const std::string& topic, const std::shared_ptr<WebSocketSession>& session);
    void leave(const std::string& topic, WebSocketSession* session);

    // Queues one text frame for every session on `topic`; returns how many it reached.
    std::size_t send(const std::string& topic, Frame frame);
    std::size_t send(const std::string& topic, std::string message);  // a Frame::Kind::message
    // Samples frames dropped for slow clients on `topic`, since the server started.
    void note_dropped(const std::string& topic, std::uint64_t frames);
    std::uint64_t dropped(const std::string& topic) const;
    std::size_t count(const std::string& topic) const;
    std::size_t count() const;
    // Sends a close frame to every session (server shutdown).
    void close_all();

private:
    std::vector<std::shared_ptr<WebSocketSession>> snapshot(const std::string* topic) const;

    mutable std::mutex mutex_;
    std::unordered_map<std::string, std::unordered_map<WebSocketSession*, std::weak_ptr<WebSocketSession>>> topics_;
    std::unordered_map<std::string, std::uint64_t> dropped_;
};

}  // namespace fulcrum::server
