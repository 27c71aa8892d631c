#include <catch2/catch.hpp>

#include <chrono>
#include <mutex>
#include <thread>

#include "server/run_manager.hpp"
#include "support/seed_values.hpp"

using fulcrum::server::RunManager;
using fulcrum::server::RunSink;
using fulcrum::test::seed_values;
using nlohmann::json;

namespace {
// Keeps what a run hands over, as the SQLite store will.
class MemorySink : public RunSink {
public:
    void on_started(std::int64_t id) override {
        std::lock_guard<std::mutex> lock(m_);
        runs_[id].started = true;
    }
    void on_samples(std::int64_t id, std::int64_t first, const std::vector<double>& rows, std::size_t cols) override {
        std::lock_guard<std::mutex> lock(m_);
        auto& r = runs_[id];
        // Batches arrive in order and without gaps.
        CHECK(first == static_cast<std::int64_t>(r.rows.size() / cols));
        r.rows.insert(r.rows.end(), rows.begin(), rows.end());
        r.cols = cols;
    }
    void on_finished(std::int64_t id, const std::string& status, const json& result, const std::string& error) override {
        std::lock_guard<std::mutex> lock(m_);
        auto& r = runs_[id];
        r.status = status;
        r.result = result;
        r.error = error;
    }
    struct Run {
        bool started = false;
        std::vector<double> rows;
        std::size_t cols = 0;
        std::string status, error;
        json result;
    };
    Run get(std::int64_t id) {
        std::lock_guard<std::mutex> lock(m_);
        return runs_[id];
    }

private:
    std::mutex m_;
    std::map<std::int64_t, Run> runs_;
};

json lqr1(double duration) {
    const auto& s = seed_values()["seesaw"];
    return {{"plant", "seesaw"}, {"duration_s", duration}, {"x0", s["initial_state"]},
            {"controller", {{"K", s["lqr"][0]["K"]}}}, {"actuator", {{"saturation_v", 6}}}};
}

void wait_done(RunManager& rm, std::int64_t id, double timeout_s = 30) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (rm.running(id) && std::chrono::steady_clock::now() < until)
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
}
}  // namespace

TEST_CASE("a run through the manager gives the same metrics as fulcrum simulate, every sample in order",
          "[run_manager]") {
    MemorySink sink;
    {
        RunManager rm(sink);
        rm.start(1, fulcrum::spec::prepare_run(lqr1(20)), false);
        wait_done(rm, 1);
        rm.stop_all();
    }
    const auto r = sink.get(1);
    REQUIRE(r.status == "completed");
    CHECK(r.started);
    REQUIRE(r.cols == 13);
    CHECK(r.rows.size() / r.cols == 20001);
    for (std::size_t k = 0; k < 20001; k += 1000) CHECK(r.rows[k * r.cols] == Approx(0.001 * k).margin(1e-12));
    const auto direct = fulcrum::spec::simulate(lqr1(20));
    CHECK(r.result["metrics"] == direct.result["metrics"]);
    CHECK(r.result["timing"]["realtime"] == false);
}

TEST_CASE("a real-time run keeps wall-clock pace and reports its lateness, stop ends it early", "[run_manager]") {
    MemorySink sink;
    RunManager rm(sink);
    const auto t0 = std::chrono::steady_clock::now();
    rm.start(2, fulcrum::spec::prepare_run(lqr1(0.3)), true);
    wait_done(rm, 2);
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    CHECK(wall >= 0.29);
    rm.stop_all();
    const auto r = sink.get(2);
    REQUIRE(r.status == "completed");
    CHECK(r.result["timing"]["realtime"] == true);
    CHECK(r.result["timing"]["samples"] == 301);
    CHECK(r.result["timing"]["lateness_max_us"].get<double>() >= r.result["timing"]["lateness_p50_us"].get<double>());
    WARN("0.3 s real-time run: lateness p50 " << r.result["timing"]["lateness_p50_us"] << " us, p99 "
                                             << r.result["timing"]["lateness_p99_us"] << " us, max "
                                             << r.result["timing"]["lateness_max_us"] << " us, overruns "
                                             << r.result["timing"]["overruns"]);

    rm.start(3, fulcrum::spec::prepare_run(lqr1(20)), true);
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    CHECK(rm.stop(3));
    wait_done(rm, 3);
    CHECK_FALSE(rm.stop(3));  // already finished
    rm.stop_all();
    const auto s = sink.get(3);
    CHECK(s.status == "stopped");
    const std::size_t rows = s.rows.size() / s.cols;
    CHECK(rows > 50);
    CHECK(rows < 2000);
}

TEST_CASE("sixteen runs at once all complete", "[run_manager]") {
    MemorySink sink;
    {
        RunManager rm(sink);
        for (int i = 0; i < 16; ++i) rm.start(100 + i, fulcrum::spec::prepare_run(lqr1(2)), false);
        for (int i = 0; i < 16; ++i) wait_done(rm, 100 + i);
        CHECK(rm.active() == 0);
    }
    for (int i = 0; i < 16; ++i) {
        const auto r = sink.get(100 + i);
        CHECK(r.status == "completed");
        CHECK(r.rows.size() / r.cols == 2001);
    }
}

TEST_CASE("two hundred very short runs started back to back all reach the sink", "[run_manager]") {
    // A 10 ms fast run can end, and be delivered, before start() returns: the writer must
    // never join a thread that start() has not stored yet.
    MemorySink sink;
    {
        RunManager rm(sink, 20);
        for (std::int64_t id = 1; id <= 200; ++id) rm.start(id, fulcrum::spec::prepare_run(lqr1(0.01)), false);
        for (std::int64_t id = 1; id <= 200; ++id) wait_done(rm, id);
        CHECK(rm.active() == 0);
    }
    for (std::int64_t id = 1; id <= 200; ++id) {
        const auto r = sink.get(id);
        CHECK(r.status == "completed");
        CHECK(r.rows.size() == 11 * r.cols);
    }
}
