#include "server/sample_ring.hpp"

#include <catch2/catch.hpp>
#include <thread>
#include <vector>

using fulcrum::server::SampleRing;

TEST_CASE("SampleRing refuses a row when full and hands rows back in order across the wrap", "[sample_ring]") {
    SampleRing ring(3, 2);
    const double rows[4][2] = {{0, 10}, {1, 11}, {2, 12}, {3, 13}};
    CHECK(ring.push_row(rows[0]));
    CHECK(ring.push_row(rows[1]));
    CHECK(ring.push_row(rows[2]));
    CHECK_FALSE(ring.push_row(rows[3]));  // capacity 3
    CHECK(ring.written() == 3);
    std::vector<double> out;
    CHECK(ring.pop(out, 2) == 2);
    CHECK(out == std::vector<double>{0, 10, 1, 11});
    CHECK(ring.push_row(rows[3]));  // lands in slot 0: the wrap
    out.clear();
    CHECK(ring.pop(out, 10) == 2);
    CHECK(out == std::vector<double>{2, 12, 3, 13});
    CHECK(ring.pop(out, 10) == 0);
    CHECK(ring.consumed() == 4);
}

TEST_CASE("SampleRing between two threads loses and reorders nothing over a million rows", "[sample_ring]") {
    // A small ring, so producer and consumer meet at full and at empty many times.
    SampleRing ring(64, 3);
    const std::int64_t N = 1000000;
    std::int64_t refused = 0;
    std::thread producer([&] {
        for (std::int64_t i = 0; i < N; ++i) {
            const double row[3] = {static_cast<double>(i), 2.0 * static_cast<double>(i), -static_cast<double>(i)};
            while (!ring.push_row(row)) {
                ++refused;
                std::this_thread::yield();
            }
        }
    });
    std::int64_t next = 0, bad = 0;
    std::vector<double> out;
    std::size_t take = 1;
    while (next < N) {
        out.clear();
        const std::size_t n = ring.pop(out, take);
        take = take % 50 + 1;  // pieces of 1 .. 50 rows
        for (std::size_t r = 0; r < n; ++r, ++next) {
            const double v = static_cast<double>(next);
            if (out[3 * r] != v || out[3 * r + 1] != 2 * v || out[3 * r + 2] != -v) ++bad;
        }
        if (n == 0) std::this_thread::yield();
    }
    producer.join();
    CHECK(bad == 0);
    CHECK(next == N);
    CHECK(ring.written() == N);
    CHECK(ring.consumed() == N);
    WARN("the producer found the 64-row ring full " << refused << " times");
}
