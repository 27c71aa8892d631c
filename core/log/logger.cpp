#include "core/log/logger.hpp"

#include <cerrno>
#include <cstdio>
#include <ctime>
#include <exception>
#include <mutex>
#include <stdexcept>
#include <unistd.h>

namespace fulcrum::log {

namespace detail {
// warn: a command that was not asked for more says only what went wrong.
std::atomic<int> g_level{static_cast<int>(Level::warn)};
}  // namespace detail

namespace {

std::mutex& write_mutex() {
    static std::mutex m;
    return m;
}

// Guarded by write_mutex(); empty means stderr.
Sink& sink() {
    static Sink s;
    return s;
}

// Straight to fd 2, finishing partial writes; EINTR is retried, any other error drops the
// rest (stderr is where an error would be reported).
void write_fd2(const char* data, std::size_t size) noexcept {
    while (size > 0) {
        const ssize_t n = ::write(2, data, size);
        if (n < 0) {
            if (errno == EINTR) continue;
            return;
        }
        data += n;
        size -= static_cast<std::size_t>(n);
    }
}

void append_escaped(std::string& out, std::string_view text) {
    static const char* const hex = "0123456789abcdef";
    for (const char c : text) {
        const auto u = static_cast<unsigned char>(c);
        if (c == '\n') out += "\\n";
        else if (c == '\r') out += "\\r";
        else if (c == '\t') out += "\\t";
        else if (u < 0x20 || u == 0x7f) {
            out += "\\x";
            out += hex[u >> 4];
            out += hex[u & 15];
        } else {
            out += c;
        }
    }
}

}  // namespace

void set_level(Level level) noexcept { detail::g_level.store(static_cast<int>(level), std::memory_order_relaxed); }

Level level() noexcept { return static_cast<Level>(detail::g_level.load(std::memory_order_relaxed)); }

Level parse_level(std::string_view name) {
    for (const Level l : {Level::error, Level::warn, Level::info, Level::debug, Level::off})
        if (name == level_name(l)) return l;
    throw std::invalid_argument("log level \"" + std::string(name) + "\" is not one of error, warn, info, debug, off");
}

const char* level_name(Level level) noexcept {
    switch (level) {
        case Level::off: return "off";
        case Level::error: return "error";
        case Level::warn: return "warn";
        case Level::info: return "info";
        case Level::debug: return "debug";
    }
    return "?";
}

std::string format_line(std::chrono::system_clock::time_point time, Level level, std::string_view component,
                        std::string_view message, const Context& context) {
    using namespace std::chrono;
    // Floor, not truncation toward zero, so times before 1970 (a test's) still format.
    const auto ms_total = duration_cast<milliseconds>(time.time_since_epoch()).count();
    long long secs = ms_total / 1000, ms = ms_total % 1000;
    if (ms < 0) {
        ms += 1000;
        secs -= 1;
    }
    const std::time_t t = static_cast<std::time_t>(secs);
    std::tm tm{};
    gmtime_r(&t, &tm);
    char stamp[80];  // 25 bytes in practice; room for any int the compiler imagines
    std::snprintf(stamp, sizeof stamp, "%04d-%02d-%02dT%02d:%02d:%02d.%03lldZ ", tm.tm_year + 1900, tm.tm_mon + 1,
                  tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, ms);

    std::string line;
    line.reserve(64 + component.size() + message.size());
    line += stamp;
    const std::string_view name = level_name(level);
    line += name;
    line.append(name.size() < 5 ? 6 - name.size() : 1, ' ');  // "warn  ", "error "
    if (context.request != 0) line += "[req " + std::to_string(context.request) + "] ";
    if (context.run != 0) line += "[run " + std::to_string(context.run) + "] ";
    append_escaped(line, component);
    line += ": ";
    append_escaped(line, message);
    constexpr std::string_view cut = "...[cut]";
    if (line.size() + 1 > kMaxLine) {
        line.resize(kMaxLine - 1 - cut.size());
        line += cut;
    }
    line += '\n';
    return line;
}

void write(Level level, std::string_view component, std::string_view message, const Context& context) noexcept {
    try {
        const std::string line = format_line(std::chrono::system_clock::now(), level, component, message, context);
        std::lock_guard<std::mutex> lock(write_mutex());
        if (sink()) sink()(line);
        else write_fd2(line.data(), line.size());
    } catch (const std::exception& e) {
        // Out of memory, or a test's sink threw: say so where it can still be seen.
        const std::string what = std::string("fulcrum log: a line was lost: ") + e.what() + "\n";
        write_fd2(what.data(), what.size());
    } catch (...) {
        static const char lost[] = "fulcrum log: a line was lost (a sink threw a non-exception)\n";
        write_fd2(lost, sizeof lost - 1);
    }
}

void set_sink(Sink s) {
    std::lock_guard<std::mutex> lock(write_mutex());
    sink() = std::move(s);
}

}  // namespace fulcrum::log
