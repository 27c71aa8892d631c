#include "server/shared_state.hpp"

#include "server/websocket_session.hpp"

namespace fulcrum::server {

void shared_state::join(const std::string& topic, const std::shared_ptr<websocket_session>& session) {
    std::lock_guard<std::mutex> lock(mutex_);
    topics_[topic][session.get()] = session;
}

void shared_state::leave(const std::string& topic, websocket_session* session) {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = topics_.find(topic);
    if (it == topics_.end()) return;
    it->second.erase(session);
    if (it->second.empty()) topics_.erase(it);
}

std::vector<std::shared_ptr<websocket_session>> shared_state::snapshot(const std::string* topic) const {
    std::vector<std::shared_ptr<websocket_session>> out;
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& [name, sessions] : topics_) {
        if (topic && name != *topic) continue;
        for (const auto& entry : sessions)
            if (auto s = entry.second.lock()) out.push_back(std::move(s));
    }
    return out;
}

std::size_t shared_state::send(const std::string& topic, Frame frame) {
    // Broadcast outside the lock: each session only posts the frame to its own strand.
    const auto sessions = snapshot(&topic);
    for (const auto& s : sessions) s->send(frame);
    return sessions.size();
}

std::size_t shared_state::send(const std::string& topic, std::string message) {
    Frame f;
    f.text = std::make_shared<const std::string>(std::move(message));
    return send(topic, std::move(f));
}

void shared_state::note_dropped(const std::string& topic, std::uint64_t frames) {
    std::lock_guard<std::mutex> lock(mutex_);
    dropped_[topic] += frames;
}

std::uint64_t shared_state::dropped(const std::string& topic) const {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = dropped_.find(topic);
    return it == dropped_.end() ? 0 : it->second;
}

std::size_t shared_state::count(const std::string& topic) const {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = topics_.find(topic);
    return it == topics_.end() ? 0 : it->second.size();
}

std::size_t shared_state::count() const {
    std::lock_guard<std::mutex> lock(mutex_);
    std::size_t n = 0;
    for (const auto& t : topics_) n += t.second.size();
    return n;
}

void shared_state::close_all() {
    for (const auto& s : snapshot(nullptr)) s->close();
}

}  // namespace fulcrum::server
