#pragma once
// The product's one logger: one line per message, to stderr (or a test's sink).
//
//   2026-12-15T19:52:01.123Z warn  [req 42] [run 7] http: write failed: Broken pipe
//   |  UTC, milliseconds     | level | context set  | component: message
//
//   log::set_level(log::parse_level("info"));    // once, at start-up; the default is warn
//   log::warn("http", "client went away", {request_id});
//   log::info("lab", "run stopped", {0, run_id});
//   if (log::enabled(log::Level::debug)) log::debug("ws", costly());
//
// Thread-safe: each line is formatted whole and goes out in one write(2) (under a mutex, so
// even a partial write is finished before another line starts): lines never interleave.
// A call whose level is filtered out costs one relaxed atomic load, but its arguments are
// still built: build costly messages under enabled(). Logging never throws.
// Never log a secret (bearer token, Authorization header, a query string with ?token=).
#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <string>
#include <string_view>

namespace fulcrum::log {

// Most severe first; a message is written when its level is <= the global level.
enum class Level : int { off = 0, error = 1, warn = 2, info = 3, debug = 4 };

// Optional context fields; 0 leaves a field out of the line (request ids and run ids
// both start at 1).
struct Context {
    std::uint64_t request = 0;  // the HTTP request id (a counter per server process)
    std::int64_t run = 0;       // the run id of the run store
};

namespace detail {
extern std::atomic<int> g_level;
}  // namespace detail

void set_level(Level level) noexcept;
Level level() noexcept;
inline bool enabled(Level level) noexcept {
    return level != Level::off && static_cast<int>(level) <= detail::g_level.load(std::memory_order_relaxed);
}

// "error", "warn", "info", "debug", "off" (exactly, lower case); anything else throws
// std::invalid_argument whose message names the allowed values.
Level parse_level(std::string_view name);
const char* level_name(Level level) noexcept;  // "error", ..., "off"

// The line as written, '\n' included. Control characters in the message or the component
// are escaped (\n, \r, \t, \xHH) so one message stays one line; a line longer than
// kMaxLine bytes is cut and ends in "...[cut]".
constexpr std::size_t kMaxLine = 4096;  // PIPE_BUF on Linux: one atomic write to a pipe
std::string format_line(std::chrono::system_clock::time_point time, Level level, std::string_view component,
                        std::string_view message, const Context& context);

// Writes the line now, whatever the global level (the inline functions below check it).
void write(Level level, std::string_view component, std::string_view message, const Context& context = {}) noexcept;

inline void error(std::string_view component, std::string_view message, const Context& context = {}) noexcept {
    if (enabled(Level::error)) write(Level::error, component, message, context);
}
inline void warn(std::string_view component, std::string_view message, const Context& context = {}) noexcept {
    if (enabled(Level::warn)) write(Level::warn, component, message, context);
}
inline void info(std::string_view component, std::string_view message, const Context& context = {}) noexcept {
    if (enabled(Level::info)) write(Level::info, component, message, context);
}
inline void debug(std::string_view component, std::string_view message, const Context& context = {}) noexcept {
    if (enabled(Level::debug)) write(Level::debug, component, message, context);
}

// Where lines go instead of stderr (tests capture them here); called with one whole line
// at a time, under the logger's mutex. nullptr: back to stderr.
using Sink = std::function<void(std::string_view line)>;
void set_sink(Sink sink);

}  // namespace fulcrum::log
