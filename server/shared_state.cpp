#include "server/shared_state.hpp"

#include "server/websocket_session.hpp"

namespace fulcrum::server {

void SharedState::join(const std::string& topic, const std::shared_ptr<WebSocketSession>& session) {
    std::lock_guard<std::mutex> lock(mutex_);
    topics_[topic][session.get()] = session;
}

void SharedState::leave(const std::string& topic, WebSocketSession* session) {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = topics_.find(topic);
    if (it == topics_.end()) return;
    it->second.erase(session);
    if (it->second.empty()) topics_.erase(it);
}

std::vector<std::shared_ptr<WebSocketSession>> SharedState::snapshot(const std::string* topic) const {
    std::vector<std::shared_ptr<WebSocketSession>> out;
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& [name, sessions] : topics_) {
        if (topic && name != *topic) continue;
        for (const auto& entry : sessions)
            if (auto s = entry.second.lock()) out.push_back(std::move(s));
    }
    return out;
}

std::size_t SharedState::send(const std::string& topic, Frame frame) {
    // Broadcast outside the lock: each session only posts the frame to its own strand.
    const auto sessions = snapshot(&topic);
    for (const auto& s : sessions) s->send(frame);
    return sessions.size();
}

std::size_t SharedState::send(const std::string& topic, std::string message) {
    Frame f;
    f.text = std::make_shared<const std::string>(std::move(message));
    return send(topic, std::move(f));
}

void SharedState::note_dropped(const std::string& topic, std::uint64_t frames) {
    std::lock_guard<std::mutex> lock(mutex_);
    dropped_[topic] += frames;
}

std::uint64_t SharedState::dropped(const std::string& topic) const {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = dropped_.find(topic);
    return it == dropped_.end() ? 0 : it->second;
}

std::size_t SharedState::count(const std::string& topic) const {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = topics_.find(topic);
    return it == topics_.end() ? 0 : it->second.size();
}

std::size_t SharedState::count() const {
    std::lock_guard<std::mutex> lock(mutex_);
    std::size_t n = 0;
    for (const auto& t : topics_) n += t.second.size();
    return n;
}

void SharedState::close_all() {
    for (const auto& s : snapshot(nullptr)) s->close();
}

}  // namespace fulcrum::server
