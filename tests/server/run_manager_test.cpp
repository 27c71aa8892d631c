#include <catch2/catch.hpp>

#include <chrono>
#include <mutex>
#include <thread>

#include "server/run_manager.hpp"
#include "support/recording_rig.hpp"
#include "support/seed_values.hpp"

using fulcrum::server::RunManager;
using fulcrum::server::RunSink;
using fulcrum::test::RecordingRig;
using fulcrum::test::RigJournal;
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
    void on_samples(std::int64_t id, std::int64_t first, const double* rows, std::int64_t n,
                    std::size_t cols) override {
        std::lock_guard<std::mutex> lock(m_);
        auto& r = runs_[id];
        // Batches arrive in order and without gaps (no Catch2 assertion off the main thread).
        if (first != static_cast<std::int64_t>(r.rows.size() / cols)) r.gaps = true;
        r.rows.insert(r.rows.end(), rows, rows + n * static_cast<std::int64_t>(cols));
        r.cols = cols;
    }
    void on_finished(std::int64_t id, const std::string& status, const json& result,
                     const std::string& error) override {
        std::lock_guard<std::mutex> lock(m_);
        auto& r = runs_[id];
        r.status = status;
        r.result = result;
        r.error = error;
    }
    void on_end_lost(std::int64_t id, const std::string& status, const json&, const std::string& error,
                     const std::string& why) override {
        std::lock_guard<std::mutex> lock(m_);
        auto& r = runs_[id];
        r.status = "lost:" + status;
        r.error = error + " | " + why;
    }
    struct Run {
        bool started = false, gaps = false;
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

json lqr1(double duration, bool realtime = false) {
    const auto& s = seed_values()["seesaw"];
    return {{"plant", "seesaw"},
            {"duration_s", duration},
            {"x0", s["initial_state"]},
            {"controller", {{"K", s["lqr"][0]["K"]}}},
            {"actuator", {{"saturation_v", 6}}},
            {"realtime", realtime}};
}

// A prepared run whose rig keeps every command it gets (tests/support/recording_rig.hpp).
fulcrum::requests::PreparedRun journaled(const json& spec, std::shared_ptr<RigJournal>& journal) {
    auto run = fulcrum::requests::prepare_run(spec);
    journal = std::make_shared<RigJournal>();
    run.rig = std::make_unique<RecordingRig>(std::move(run.rig), journal);
    return run;
}

// The rig got real commands, then a zero as its last, and was deactivated once.
void check_safe_stop(const RigJournal& j) {
    std::lock_guard<std::mutex> lock(j.mutex);
    REQUIRE(j.commands.size() >= 2);
    CHECK(j.commands.back().isZero(0.0));
    CHECK(j.commands.front().cwiseAbs().maxCoeff() > 0.1);
    CHECK_FALSE(j.active);
    CHECK(j.deactivations == 1);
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
        rm.start(1, fulcrum::requests::prepare_run(lqr1(20)));
        wait_done(rm, 1);
        rm.stop_all();
    }
    const auto r = sink.get(1);
    REQUIRE(r.status == "completed");
    CHECK(r.started);
    CHECK_FALSE(r.gaps);
    REQUIRE(r.cols == 13);
    CHECK(r.rows.size() / r.cols == 20001);
    for (std::size_t k = 0; k < 20001; k += 1000) CHECK(r.rows[k * r.cols] == Approx(0.001 * k).margin(1e-12));
    const auto direct = fulcrum::requests::simulate(lqr1(20));
    CHECK(r.result["metrics"] == direct.result["metrics"]);
    CHECK(r.result["timing"]["realtime"] == false);
}

TEST_CASE("a real-time run keeps wall-clock pace and reports its lateness, stop ends it early", "[run_manager]") {
    MemorySink sink;
    RunManager rm(sink);
    const auto t0 = std::chrono::steady_clock::now();
    rm.start(2, fulcrum::requests::prepare_run(lqr1(0.3, true)));
    wait_done(rm, 2);
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    CHECK(wall >= 0.29);
    rm.stop_all();
    const auto r = sink.get(2);
    REQUIRE(r.status == "completed");
    CHECK(r.result["timing"]["realtime"] == true);
    CHECK(r.result["timing"]["samples"] == 301);
    CHECK(r.result["timing"]["lateness_max_us"].get<double>() >= r.result["timing"]["lateness_p50_us"].get<double>());
    WARN("0.3 s real-time run: lateness p50 "
         << r.result["timing"]["lateness_p50_us"] << " us, p99 " << r.result["timing"]["lateness_p99_us"] << " us, max "
         << r.result["timing"]["lateness_max_us"] << " us, overruns " << r.result["timing"]["overruns"]);

    rm.start(3, fulcrum::requests::prepare_run(lqr1(20, true)));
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
        for (int i = 0; i < 16; ++i) rm.start(100 + i, fulcrum::requests::prepare_run(lqr1(2)));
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
        for (std::int64_t id = 1; id <= 200; ++id) rm.start(id, fulcrum::requests::prepare_run(lqr1(0.01)));
        for (std::int64_t id = 1; id <= 200; ++id) wait_done(rm, id);
        CHECK(rm.active() == 0);
    }
    for (std::int64_t id = 1; id <= 200; ++id) {
        const auto r = sink.get(id);
        CHECK(r.status == "completed");
        CHECK(r.rows.size() == 11 * r.cols);
    }
}

TEST_CASE("server safe stop: the last command is zero at the end of a run, on stop, on shutdown",
          "[run_manager][safe_stop]") {
    MemorySink sink;
    std::shared_ptr<RigJournal> ended, stopped, shutdown, destroyed;
    {
        RunManager rm(sink);
        rm.start(1, journaled(lqr1(0.5), ended));
        wait_done(rm, 1);
        rm.start(2, journaled(lqr1(20, true), stopped));
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        CHECK(rm.stop(2));
        wait_done(rm, 2);
        rm.start(3, journaled(lqr1(20, true), shutdown));
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        rm.stop_all();  // what the server does on SIGTERM
        rm.start(4, journaled(lqr1(20, true), destroyed));
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }  // the manager's destructor, with run 4 still going
    CHECK(sink.get(1).status == "completed");
    CHECK(sink.get(2).status == "stopped");
    CHECK(sink.get(3).status == "stopped");
    CHECK(sink.get(4).status == "stopped");
    for (const auto* j : {ended.get(), stopped.get(), shutdown.get(), destroyed.get()}) check_safe_stop(*j);
}

TEST_CASE("server safe stop when the rig fails mid-run: failed, with the rig's reason, last command zero",
          "[run_manager][safe_stop]") {
    MemorySink sink;
    std::shared_ptr<RigJournal> journal;
    {
        RunManager rm(sink);
        auto run = fulcrum::requests::prepare_run(lqr1(5));
        journal = std::make_shared<RigJournal>();
        auto rig = std::make_unique<RecordingRig>(std::move(run.rig), journal);
        rig->fail_read_at(300, fulcrum::core::RigStatus::error);
        run.rig = std::move(rig);
        rm.start(9, std::move(run));
        wait_done(rm, 9);
    }
    const auto r = sink.get(9);
    CHECK(r.status == "failed");
    CHECK_THAT(r.error, Catch::Contains("injected read failure"));
    CHECK(r.rows.size() / r.cols == 300);  // the samples before the fault are kept
    CHECK(r.result["metrics"].is_object());
    check_safe_stop(*journal);
}

namespace {
// A store that cannot take a run's end (a full disk), or, when `busy_rows`, any row at all (a
// file another process holds): what the manager must give up on instead of waiting forever.
class RefusingSink : public MemorySink {
public:
    explicit RefusingSink(bool busy_rows) : busy_rows_(busy_rows) {}
    void on_samples(std::int64_t id, std::int64_t first, const double* rows, std::int64_t n,
                    std::size_t cols) override {
        if (busy_rows_) throw fulcrum::server::SinkBusy("database is locked");
        MemorySink::on_samples(id, first, rows, n, cols);
    }
    void on_finished(std::int64_t, const std::string&, const json&, const std::string&) override {
        throw std::runtime_error("set run status: database or disk is full (13)");
    }

private:
    bool busy_rows_;
};
}  // namespace

TEST_CASE("a run whose end the sink cannot take is given up after kEndRetryS, not retried forever", "[run_manager]") {
    RefusingSink sink(false);
    RunManager rm(sink);
    const auto t0 = std::chrono::steady_clock::now();
    rm.start(1, fulcrum::requests::prepare_run(lqr1(1)));
    wait_done(rm, 1, RunManager::kEndRetryS + 10);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    CHECK_FALSE(rm.running(1));
    CHECK(s >= RunManager::kEndRetryS - 0.5);
    CHECK(s < RunManager::kEndRetryS + 5);
    const auto r = sink.get(1);
    CHECK(r.status == "lost:completed");
    CHECK_THAT(r.error, Catch::Contains("database or disk is full"));
    CHECK(r.rows.size() / 13 == 1001);  // every row was taken; only the end was lost
}

TEST_CASE("stop_all gives up on a sink that stays busy after its bound, saying which rows were lost", "[run_manager]") {
    RefusingSink sink(true);
    RunManager rm(sink);
    rm.start(1, fulcrum::requests::prepare_run(lqr1(20, true)));
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    const auto t0 = std::chrono::steady_clock::now();
    rm.stop_all(1.0);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    CHECK(s < 4);  // 1 s, then the writer's next pass
    CHECK_FALSE(rm.running(1));
    const auto r = sink.get(1);
    CHECK(r.status == "lost:stopped");
    CHECK_THAT(r.error, Catch::Contains("database is locked") && Catch::Contains("were not stored"));
}
