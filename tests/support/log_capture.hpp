#pragma once
// The log lines (core/log) written while it lives, at `level` and above; the level and the
// sink are put back when it goes. For tests that check what the server says.
#include <algorithm>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include "core/log/logger.hpp"

namespace fulcrum::test {

class LogCapture {
public:
    explicit LogCapture(log::Level level = log::Level::info) : before_(log::level()) {
        log::set_level(level);
        log::set_sink([this](std::string_view line) {
            std::lock_guard<std::mutex> lock(mutex_);
            lines_.emplace_back(line);
        });
    }
    ~LogCapture() { stop(); }
    LogCapture(const LogCapture&) = delete;
    LogCapture& operator=(const LogCapture&) = delete;

    // Stops capturing (idempotent): the lines are kept.
    void stop() {
        if (stopped_) return;
        stopped_ = true;
        log::set_sink(nullptr);
        log::set_level(before_);
    }
    std::vector<std::string> lines() const {
        std::lock_guard<std::mutex> lock(mutex_);
        return lines_;
    }
    // Lines that contain `needle`.
    long count(const std::string& needle) const {
        std::lock_guard<std::mutex> lock(mutex_);
        return std::count_if(lines_.begin(), lines_.end(),
                             [&](const std::string& l) { return l.find(needle) != std::string::npos; });
    }

private:
    log::Level before_;
    bool stopped_ = false;
    mutable std::mutex mutex_;
    std::vector<std::string> lines_;
};

}  // namespace fulcrum::test
