#include "core/runtime/recording.hpp"

#include <atomic>
#include <catch2/catch.hpp>
#include <sstream>
#include <thread>
#include <vector>

#include "core/runtime/csv_writer.hpp"

using namespace fulcrum::core;

namespace {
// 1 state, 1 input, 1 measurement: t, s, u, s_hat, s_meas, mode = 6 columns.
SampleLayout small() { return SampleLayout({{"s", "m"}}, {{"u", "V"}}, {{"s", "m"}}); }
}  // namespace

TEST_CASE("a Recording refuses a row when full and reads columns by role", "[recording]") {
    Recording rec(small(), 2);
    const double a[6] = {0, 1, 2, 3, 4, 0}, b[6] = {0.001, 5, 6, 7, 8, 1}, c[6] = {};
    CHECK(rec.append(a));
    CHECK(rec.append(b));
    CHECK_FALSE(rec.append(c));
    CHECK(rec.rows() == 2);
    CHECK(rec.state(0)(1) == 5);
    CHECK(rec.input(0)(0) == 2);
    CHECK(rec.estimate(0)(1) == 7);
    CHECK(rec.measurement(0)(0) == 4);
    CHECK(rec.mode()(1) == 1);
    CHECK(rec.time()(1) == 0.001);
    CHECK_THROWS_AS(rec.column(6), std::out_of_range);
}

TEST_CASE("Recording::from_rows refuses values that are not whole rows", "[recording]") {
    CHECK_THROWS_AS(Recording::from_rows(small(), std::vector<double>(7, 0.0)), std::invalid_argument);
    const auto r = Recording::from_rows(small(), std::vector<double>(12, 1.0));
    CHECK(r->rows() == 2);
}

TEST_CASE("a Recording read by another thread while written loses and reorders nothing over a million rows",
          "[recording]") {
    const std::int64_t N = 1000000;
    Recording rec(small(), N);
    std::atomic<bool> refused{false};
    std::thread producer([&] {
        for (std::int64_t i = 0; i < N; ++i) {
            const double v = static_cast<double>(i);
            const double row[6] = {v, 2 * v, -v, 3 * v, 4 * v, static_cast<double>(i % 3)};
            if (!rec.append(row)) refused = true;  // no REQUIRE off the main thread (Catch2)
        }
    });
    std::int64_t next = 0, bad = 0, polls = 0;
    while (next < N) {
        const std::int64_t published = rec.rows();
        ++polls;
        for (; next < published; ++next) {
            const double* r = rec.row(next);
            const double v = static_cast<double>(next);
            if (r[0] != v || r[1] != 2 * v || r[2] != -v || r[3] != 3 * v || r[4] != 4 * v) ++bad;
        }
        if (published == next) std::this_thread::yield();
    }
    producer.join();
    CHECK_FALSE(refused);
    CHECK(bad == 0);
    CHECK(next == N);
    WARN("the reader polled " << polls << " times");
}

TEST_CASE("a Recording with the held column reads it by role, and the CSV writes it as 0 / 1 after mode",
          "[recording][held]") {
    Recording rec(small().with_held(), 3);
    const double a[7] = {0, 1, 2, 3, 4, 0, 0}, b[7] = {0.001, 1, 2, 3, 4, 1, 1}, c[7] = {0.002, 5, 6, 7, 8.5, 0, 0};
    CHECK(rec.append(a));
    CHECK(rec.append(b));
    CHECK(rec.append(c));
    CHECK(rec.held()(0) == 0);
    CHECK(rec.held()(1) == 1);
    CHECK(rec.mode()(1) == 1);
    CHECK(rec.held_rows() == 1);
    Recording plain(small(), 1);
    CHECK_THROWS_AS(plain.held(), std::logic_error);
    CHECK(plain.held_rows() == 0);
    std::ostringstream csv;
    write_csv(rec, csv);
    CHECK(csv.str() ==
          "t_s,s_m,u_V,s_hat_m,s_meas_m,mode,held\n"
          "0.000000,1,2,3,4,0,0\n"
          "0.001000,1,2,3,4,1,1\n"
          "0.002000,5,6,7,8.5,0,0\n");
}
