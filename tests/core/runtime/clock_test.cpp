#include "core/runtime/clock.hpp"

#include <catch2/catch.hpp>
#include <chrono>
#include <ctime>
#include <thread>

using namespace fulcrum::core;

TEST_CASE("the simulated clock is at the deadline it was asked for, at once", "[clock]") {
    SimulatedClock c;
    c.start();
    CHECK(c.wait_until(12.5) == 0.0);
    CHECK(c.elapsed() == 12.5);
    CHECK_FALSE(c.is_real_time());
}

TEST_CASE("the wall clock never wakes before an absolute deadline, sleeping or spinning", "[clock]") {
    for (const double spin : {0.0, 200e-6}) {
        WallClock c(spin);
        c.start();
        for (int k = 1; k <= 20; ++k) {
            const double late = c.wait_until(k * 1e-3);
            CHECK(late >= 0.0);
            CHECK(c.elapsed() >= k * 1e-3);
        }
        // A deadline already past returns at once with its lateness.
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
        CHECK(c.wait_until(0.021) > 0.003);
    }
}

TEST_CASE("the rig-paced clock does not wait and reports how late the rig's sample is", "[clock]") {
    RigPacedClock c;
    c.start();
    const auto t0 = std::chrono::steady_clock::now();
    CHECK(c.wait_until(1.0) == 0.0);  // 1 s ahead: the rig's read will do the waiting
    CHECK(std::chrono::steady_clock::now() - t0 < std::chrono::milliseconds(100));
    std::this_thread::sleep_for(std::chrono::milliseconds(3));
    CHECK(c.wait_until(0.001) > 0.001);
}

TEST_CASE("the rig-paced clock's deadline is one period after the last sample arrived", "[clock]") {
    using namespace std::chrono;
    RigPacedClock c;
    c.start();
    std::this_thread::sleep_for(milliseconds(20));
    // Sample 0 arrives 20 ms after the loop started waiting: that is t = 0, not 20 ms late.
    c.sample_arrived(0.0, 0.0);
    CHECK(c.wait_until(0.001) == 0.0);
    CHECK(c.elapsed() < 0.001);
    // Sample 5 arrives (the rig ticks slower than this machine: drift, not lateness), but it
    // had waited 3 ms in the line before the loop took it: the loop is 3 ms behind.
    std::this_thread::sleep_for(milliseconds(30));
    c.sample_arrived(0.005, 0.003);
    CHECK(c.elapsed() == Approx(0.008).margin(0.0015));
    CHECK(c.elapsed() > 0.006);  // past the deadline of sample 6: an overrun
}

TEST_CASE("a wall-clock loop that is behind still gives its CPU away, spinning or not", "[clock]") {
    // Deadlines 1 us apart that a loop cannot meet: every wait finds its deadline past. Without
    // the yield, 2,000 such waits take a few microseconds of wall time, all of it on the CPU.
    for (const double spin : {0.0, 200e-6}) {
        WallClock c(spin);
        c.start();
        std::this_thread::sleep_for(std::chrono::milliseconds(20));  // everything below is late
        timespec cpu0{}, cpu1{};
        clock_gettime(CLOCK_THREAD_CPUTIME_ID, &cpu0);
        const auto w0 = std::chrono::steady_clock::now();
        for (int k = 1; k <= 2000; ++k) CHECK(c.wait_until(k * 1e-6) > 0.0);
        const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
        clock_gettime(CLOCK_THREAD_CPUTIME_ID, &cpu1);
        const double cpu = (cpu1.tv_sec - cpu0.tv_sec) + 1e-9 * (cpu1.tv_nsec - cpu0.tv_nsec);
        // Each late wait sleeps a tenth of its 1 us period (the kernel makes that ~50 us):
        // the thread is off the CPU most of the time.
        CHECK(wall > 2000 * 0.1e-6);
        CHECK(cpu < 0.5 * wall);
    }
}
