#include <catch2/catch.hpp>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <unistd.h>
#include <vector>

#include "core/log/logger.hpp"

// Not `log`: at global scope that is also ::log(double) from <cmath>.
namespace flog = fulcrum::log;
using Catch::Matchers::Contains;
using Catch::Matchers::StartsWith;

namespace {

// Captures what is logged while it lives; puts the level and stderr back after.
struct Capture {
    explicit Capture(flog::Level level) : saved(flog::level()) {
        flog::set_level(level);
        flog::set_sink([this](std::string_view line) { lines.emplace_back(line); });
    }
    ~Capture() {
        flog::set_sink(nullptr);
        flog::set_level(saved);
    }
    flog::Level saved;
    std::vector<std::string> lines;
};

// 2026-12-15T19:52:01Z is 1797364321 s after the epoch (`date -u -d 2026-12-15T19:52:01Z +%s`).
std::chrono::system_clock::time_point at_ms(long long ms) {
    return std::chrono::system_clock::time_point(std::chrono::milliseconds(ms));
}

}  // namespace

TEST_CASE("a log line: UTC time with ms, padded level, context fields, component, message", "[log]") {
    const auto t = at_ms(1797364321LL * 1000 + 123);
    CHECK(flog::format_line(t, flog::Level::warn, "http", "write failed", {42, 7}) ==
          "2026-12-15T19:52:01.123Z warn  [req 42] [run 7] http: write failed\n");
    CHECK(flog::format_line(t, flog::Level::error, "server", "boom", {}) ==
          "2026-12-15T19:52:01.123Z error server: boom\n");
    CHECK(flog::format_line(t, flog::Level::info, "lab", "run started", {0, 12}) ==
          "2026-12-15T19:52:01.123Z info  [run 12] lab: run started\n");
    CHECK(flog::format_line(t, flog::Level::debug, "ws", "m", {5}) == "2026-12-15T19:52:01.123Z debug [req 5] ws: m\n");
    // Milliseconds are zero-padded, and a time before the epoch rounds down, not toward zero.
    CHECK_THAT(flog::format_line(at_ms(1797364321LL * 1000 + 7), flog::Level::info, "c", "m", {}),
               StartsWith("2026-12-15T19:52:01.007Z "));
    CHECK_THAT(flog::format_line(at_ms(-1), flog::Level::info, "c", "m", {}), StartsWith("1969-12-31T23:59:59.999Z "));
    CHECK_THAT(flog::format_line(at_ms(0), flog::Level::info, "c", "m", {}), StartsWith("1970-01-01T00:00:00.000Z "));
}

TEST_CASE("one message stays one line: control characters are escaped, a long line is cut", "[log]") {
    const auto t = at_ms(0);
    CHECK(flog::format_line(t, flog::Level::warn, "http", "a\nb\r\tc\x01", {}) ==
          "1970-01-01T00:00:00.000Z warn  http: a\\nb\\r\\tc\\x01\n");
    const std::string line = flog::format_line(t, flog::Level::warn, "http", std::string(10000, 'x'), {});
    CHECK(line.size() == flog::kMaxLine);
    CHECK_THAT(line, Contains("xxx...[cut]\n"));
    CHECK(line.find('\n') == line.size() - 1);
}

TEST_CASE("messages above the global level are not written", "[log]") {
    SECTION("warn passes error and warn") {
        Capture c(flog::Level::warn);
        flog::error("t", "e");
        flog::warn("t", "w");
        flog::info("t", "i");
        flog::debug("t", "d");
        REQUIRE(c.lines.size() == 2);
        CHECK_THAT(c.lines[0], Contains(" error t: e\n"));
        CHECK_THAT(c.lines[1], Contains(" warn  t: w\n"));
        CHECK(flog::enabled(flog::Level::warn));
        CHECK_FALSE(flog::enabled(flog::Level::info));
    }
    SECTION("debug passes everything") {
        Capture c(flog::Level::debug);
        flog::error("t", "e");
        flog::warn("t", "w");
        flog::info("t", "i");
        flog::debug("t", "d");
        CHECK(c.lines.size() == 4);
    }
    SECTION("off passes nothing, not even errors") {
        Capture c(flog::Level::off);
        flog::error("t", "e");
        CHECK(c.lines.empty());
        CHECK_FALSE(flog::enabled(flog::Level::error));
        CHECK_FALSE(flog::enabled(flog::Level::off));
    }
    SECTION("write() is unconditional, for callers that checked enabled() themselves") {
        Capture c(flog::Level::error);
        flog::write(flog::Level::debug, "t", "d", {3});
        REQUIRE(c.lines.size() == 1);
        CHECK_THAT(c.lines[0], Contains(" debug [req 3] t: d\n"));
    }
}

TEST_CASE("parse_level takes the five names and names them when refusing anything else", "[log]") {
    CHECK(flog::parse_level("error") == flog::Level::error);
    CHECK(flog::parse_level("warn") == flog::Level::warn);
    CHECK(flog::parse_level("info") == flog::Level::info);
    CHECK(flog::parse_level("debug") == flog::Level::debug);
    CHECK(flog::parse_level("off") == flog::Level::off);
    for (const char* bad : {"", "INFO", "warning", "info ", "3"}) {
        INFO("value: \"" << bad << "\"");
        try {
            flog::parse_level(bad);
            FAIL("no exception");
        } catch (const std::invalid_argument& e) {
            CHECK_THAT(e.what(), Contains(std::string("\"") + bad + "\""));
            CHECK_THAT(e.what(), Contains("error, warn, info, debug, off"));
        }
    }
}

TEST_CASE("lines written to stderr by concurrent threads never interleave", "[log]") {
    // fd 2 goes to a temporary file for the test; each line must come out whole.
    std::FILE* file = std::tmpfile();
    REQUIRE(file);
    std::fflush(stderr);
    const int saved_fd = ::dup(2);
    REQUIRE(saved_fd >= 0);
    REQUIRE(::dup2(::fileno(file), 2) == 2);
    const flog::Level saved_level = flog::level();
    flog::set_level(flog::Level::info);

    constexpr int kThreads = 8, kLines = 500;
    // Long enough (~1.5 KB) that a torn write would show inside the message.
    const std::string filler(1500, '.');
    std::vector<std::thread> threads;
    for (int t = 0; t < kThreads; ++t)
        threads.emplace_back([t, &filler] {
            for (int i = 0; i < kLines; ++i)
                flog::info("thread" + std::to_string(t), "line " + std::to_string(i) + " " + filler + "end",
                           {static_cast<std::uint64_t>(t + 1)});
        });
    for (auto& th : threads) th.join();

    flog::set_level(saved_level);
    ::dup2(saved_fd, 2);
    ::close(saved_fd);

    std::rewind(file);
    std::string text;
    char buf[65536];
    for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, file)) > 0;) text.append(buf, n);
    std::fclose(file);

    const std::regex shape(
        R"(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z info  \[req (\d)\] thread(\d): line (\d+) \.{1500}end)");
    std::map<int, int> next;  // per thread: the next line number expected (each thread's lines stay in order)
    std::istringstream in(text);
    int count = 0, malformed = 0, out_of_order = 0;
    for (std::string line; std::getline(in, line); ++count) {
        std::smatch m;
        if (!std::regex_match(line, m, shape) || std::stoi(m[1]) != std::stoi(m[2]) + 1) {
            ++malformed;
            continue;
        }
        const int t = std::stoi(m[2]), i = std::stoi(m[3]);
        if (i != next[t]) ++out_of_order;
        next[t] = i + 1;
    }
    CHECK(count == kThreads * kLines);
    CHECK(malformed == 0);
    CHECK(out_of_order == 0);
    CHECK((!text.empty() && text.back() == '\n'));
}
