#include "core/runtime/control_loop.hpp"

#include <catch2/catch.hpp>
#include <chrono>
#include <set>
#include <stdexcept>
#include <thread>

#include "core/plants/plant_registry.hpp"
#include "core/runtime/estimator.hpp"
#include "core/runtime/runner.hpp"
#include "core/runtime/simulated_rig.hpp"
#include "support/holding_rig.hpp"
#include "support/recording_rig.hpp"
#include "support/seed_values.hpp"

using namespace fulcrum::core;
using fulcrum::test::RecordingRig;

namespace {

// A controller in front of the seed's LQR1 state feedback that can misbehave on purpose.
class Wrapped final : public Controller {
public:
    explicit Wrapped(std::unique_ptr<Controller> inner) : inner_(std::move(inner)) {}
    long throw_at = -1;  // update index that throws
    long stop_at = -1;   // update index that sets *stop
    std::atomic<bool>* stop = nullptr;
    std::chrono::microseconds work{0};  // extra time each update takes
    void reset(const Eigen::VectorXd& y0) override { inner_->reset(y0); }
    const Eigen::VectorXd& update(double t, const Eigen::VectorXd& y, const Eigen::VectorXd& u_prev) override {
        const long k = updates_++;
        if (k == throw_at) throw std::runtime_error("injected controller fault");
        if (k == stop_at && stop) stop->store(true);
        if (work.count() > 0) std::this_thread::sleep_for(work);
        return inner_->update(t, y, u_prev);
    }
    const Eigen::VectorXd& estimate() const override { return inner_->estimate(); }
    int mode() const override { return inner_->mode(); }

private:
    std::unique_ptr<Controller> inner_;
    long updates_ = 0;
};

struct Bench {
    std::unique_ptr<Plant> plant = make_plant("seesaw");
    std::unique_ptr<RecordingRig> rig;
    std::unique_ptr<Wrapped> controller;
    SampleLayout layout;
    double dt = 1e-3;

    Bench() {
        Eigen::VectorXd x0(4);
        x0 << -0.374, 0.212232037043, 0, 0;  // seed 000's start: the motor works hard at first
        auto sim = std::make_unique<SimulatedRig>(*plant, SimulatedRigConfig{}, x0, dt);
        layout = sim->layout();
        rig = std::make_unique<RecordingRig>(std::move(sim));
        StateFeedbackConfig fb;
        fb.K = fulcrum::test::to_matrix(fulcrum::test::seed_values()["seesaw"]["lqr"][0]["K"]);
        fb.x_op = Eigen::VectorXd::Zero(4);
        fb.u_op = Eigen::VectorXd::Zero(1);
        controller =
            std::make_unique<Wrapped>(make_state_feedback(fb, make_high_pass(4, {0, 1}, {2, 3}, dt, 50.0), dt));
    }
    LoopResult run(double T, Clock& clock, int overrun_stop = 0, std::int64_t capacity = -1,
                   const std::atomic<bool>* stop = nullptr) {
        Recording rec(layout, capacity >= 0 ? capacity : sample_count(T, dt));
        LoopOptions o;
        o.duration_s = T;
        o.dt_s = dt;
        o.overrun_stop = overrun_stop;
        o.stop = stop;
        return run_loop(*rig, *controller, clock, rec, o);
    }
    // The rig got real commands, the last one was zero, and it was deactivated once.
    void check_safe_stop() const {
        const auto cmds = rig->commands();
        REQUIRE(cmds.size() >= 2);
        CHECK(cmds.back().isZero(0.0));
        CHECK(cmds.front().cwiseAbs().maxCoeff() > 0.1);  // seed start: the loop was really driving
        CHECK_FALSE(rig->active());
        CHECK(rig->deactivations() == 1);
    }
};

}  // namespace

TEST_CASE("safe stop at the end of a run: the last command is zero", "[loop][safe_stop]") {
    Bench b;
    SimulatedClock clock;
    const LoopResult r = b.run(0.5, clock);
    CHECK(r.reason == StopReason::completed);
    CHECK(r.samples == 501);
    CHECK(b.rig->commands().size() == 502);  // one per sample, then the zero
    b.check_safe_stop();
}

TEST_CASE("safe stop on a user's stop request", "[loop][safe_stop]") {
    Bench b;
    std::atomic<bool> stop{false};
    b.controller->stop = &stop;
    b.controller->stop_at = 100;
    SimulatedClock clock;
    const LoopResult r = b.run(5.0, clock, 0, -1, &stop);
    CHECK(r.reason == StopReason::user_stop);
    CHECK(r.samples == 101);  // the sample in which the stop came is recorded
    b.check_safe_stop();
}

TEST_CASE("safe stop when the rig fails", "[loop][safe_stop]") {
    Bench b;
    b.rig->fail_read_at(50, RigStatus::timeout);
    SimulatedClock clock;
    const LoopResult r = b.run(5.0, clock);
    CHECK(r.reason == StopReason::rig_error);
    CHECK(r.samples == 50);
    CHECK_THAT(r.error, Catch::Contains("timeout") && Catch::Contains("injected read failure"));
    b.check_safe_stop();
}

TEST_CASE("safe stop when the controller throws", "[loop][safe_stop]") {
    Bench b;
    b.controller->throw_at = 30;
    SimulatedClock clock;
    const LoopResult r = b.run(5.0, clock);
    CHECK(r.reason == StopReason::exception);
    CHECK(r.samples == 30);
    CHECK_THAT(r.error, Catch::Contains("injected controller fault"));
    b.check_safe_stop();
}

TEST_CASE("safe stop after too many consecutive overruns", "[loop][safe_stop]") {
    Bench b;
    b.controller->work = std::chrono::microseconds(3000);  // every sample takes 3 dt
    WallClock clock;
    const LoopResult r = b.run(5.0, clock, 4);
    CHECK(r.reason == StopReason::overrun_limit);
    CHECK(r.samples == 4);
    CHECK(r.max_consecutive_overruns == 4);
    CHECK_THAT(r.error, Catch::Contains("4 consecutive samples overran"));
    b.check_safe_stop();
}

TEST_CASE("safe stop when the recording is full", "[loop][safe_stop]") {
    Bench b;
    SimulatedClock clock;
    const LoopResult r = b.run(5.0, clock, 0, 200);
    CHECK(r.reason == StopReason::recording_full);
    CHECK(r.samples == 200);
    b.check_safe_stop();
}

TEST_CASE("a rig that cannot be activated is stopped again and reported", "[loop][safe_stop]") {
    class Refusing final : public Rig {
    public:
        std::vector<Channel> ch{{"u", "V"}};
        Eigen::VectorXd v = Eigen::VectorXd::Zero(1);
        std::string err = "amplifier fault";
        int writes = 0, deactivates = 0;
        const std::vector<Channel>& measured_channels() const override { return ch; }
        const std::vector<Channel>& command_channels() const override { return ch; }
        RigStatus configure() override { return RigStatus::ok; }
        RigStatus activate() override { return RigStatus::error; }
        RigStatus read(double, double) override { return RigStatus::ok; }
        RigStatus write(double, double, const Eigen::VectorXd& u) override {
            ++writes;
            v = u;
            return RigStatus::ok;
        }
        RigStatus deactivate() override {
            ++deactivates;
            return RigStatus::ok;
        }
        const Eigen::VectorXd& measurements() const override { return v; }
        const Eigen::VectorXd& applied() const override { return v; }
        const std::string& last_error() const override { return err; }
    } rig;
    try {
        RigSession s(rig);
        FAIL("no error");
    } catch (const RigError& e) {
        CHECK(e.status() == RigStatus::error);
        CHECK_THAT(e.what(), Catch::Contains("activated") && Catch::Contains("amplifier fault"));
    }
    CHECK(rig.writes == 1);  // the zero command
    CHECK(rig.v.isZero(0.0));
    CHECK(rig.deactivates == 1);
}

TEST_CASE("the runner records the same run whether it runs in simulated or wall-clock time", "[loop][runner]") {
    // The clock decides when, never what: the samples of a 0.2 s real-time run equal those of
    // the same run in simulated time, bit for bit.
    Bench fast, real;
    Recording a(fast.layout, sample_count(0.2, 1e-3)), b(real.layout, sample_count(0.2, 1e-3));
    RunOptions ro;
    const RunOutcome fa = run_experiment(*fast.rig, *fast.controller, a, 0.2, 1e-3, ro);
    ro.realtime = true;
    const RunOutcome re = run_experiment(*real.rig, *real.controller, b, 0.2, 1e-3, ro);
    CHECK(fa.status() == "completed");
    CHECK(re.status() == "completed");
    CHECK(fa.timing.clock == "simulated");
    CHECK(re.timing.clock == "wall");
    CHECK(re.timing.wall_s >= 0.2);  // never early: sleeps to absolute deadlines
    REQUIRE(a.rows() == b.rows());
    CHECK(std::equal(a.data(), a.data() + a.rows() * a.width(), b.data()));
    CHECK(re.timing.lateness_max_us >= re.timing.lateness_p99_us);
    CHECK(re.timing.lateness_p99_us >= re.timing.lateness_p50_us);
}

namespace {

// The seesaw bench on a rig that holds the reads at `holds` (tests/support/holding_rig.hpp),
// recorded in the layout with the held column, behind a RecordingRig for the safe-stop checks.
struct HoldingBench {
    std::unique_ptr<Plant> plant = make_plant("seesaw");
    std::unique_ptr<RecordingRig> rig;
    std::unique_ptr<Controller> controller;
    SampleLayout layout;
    double dt = 1e-3;

    explicit HoldingBench(std::set<long> holds) {
        Eigen::VectorXd x0(4);
        x0 << -0.374, 0.212232037043, 0, 0;
        auto sim = std::make_unique<SimulatedRig>(*plant, SimulatedRigConfig{}, x0, dt);
        layout = sim->layout().with_held();
        rig = std::make_unique<RecordingRig>(
            std::make_unique<fulcrum::test::HoldingRig>(std::move(sim), std::move(holds)));
        StateFeedbackConfig fb;
        fb.K = fulcrum::test::to_matrix(fulcrum::test::seed_values()["seesaw"]["lqr"][0]["K"]);
        fb.x_op = Eigen::VectorXd::Zero(4);
        fb.u_op = Eigen::VectorXd::Zero(1);
        controller = make_state_feedback(fb, make_high_pass(4, {0, 1}, {2, 3}, dt, 50.0), dt);
    }
    // A 1 s run on the simulated clock into `rec`, at most max_held held rows.
    LoopResult run(Recording& rec, std::int64_t max_held) {
        LoopOptions o;
        o.duration_s = 1.0;
        o.dt_s = dt;
        o.max_held_samples = max_held;
        SimulatedClock clock;
        return run_loop(*rig, *controller, clock, rec, o);
    }
};

}  // namespace

TEST_CASE(
    "held rows are marked 1 in the recording, exactly those, and counted, and within max_held_samples the run "
    "completes",
    "[loop][held]") {
    const std::set<long> holds = {100, 101, 400, 777, 1000};  // 5 of 1001, the last row among them
    HoldingBench b(holds);
    Recording rec(b.layout, sample_count(1.0, b.dt));
    const LoopResult r = b.run(rec, 10);
    CHECK(r.reason == StopReason::completed);
    CHECK(r.samples == 1001);
    CHECK(r.held_samples == 5);
    CHECK(rec.held_rows() == 5);
    REQUIRE(rec.rows() == 1001);
    const auto held = rec.held();
    const auto y = rec.measurement(0);
    long marked = 0, wrong = 0;
    for (long k = 0; k < 1001; ++k) {
        const bool want = holds.count(k) > 0;
        marked += held(k) == 1.0 ? 1 : 0;
        wrong += held(k) != (want ? 1.0 : 0.0) ? 1 : 0;
        if (want) CHECK(y(k) == y(k - 1));  // a held row repeats the measurement before it
    }
    CHECK(marked == 5);
    CHECK(wrong == 0);
}

TEST_CASE("held rows past max_held_samples stop the run (held_limit) at the row that passes it, and the run failed",
          "[loop][held]") {
    std::set<long> holds;
    for (long k = 50; k < 250; k += 10) holds.insert(k);  // the 11th is read 150
    {
        HoldingBench b(holds);
        Recording rec(b.layout, sample_count(1.0, b.dt));
        const LoopResult r = b.run(rec, 10);
        CHECK(r.reason == StopReason::held_limit);
        CHECK(std::string(to_string(r.reason)) == "held_limit");
        CHECK(r.held_samples == 11);
        CHECK(r.samples == 151);  // rows 0 .. 150: the 11th held row is recorded
        CHECK(rec.rows() == 151);
        CHECK(rec.held_rows() == 11);
        CHECK(rec.held()(150) == 1.0);
        CHECK_THAT(r.error, Catch::Contains("11 of the 151 rows so far were held (not measured): more than "
                                            "max_held_samples = 10"));
        const auto cmds = b.rig->commands();
        REQUIRE(!cmds.empty());
        CHECK(cmds.back().isZero(0.0));  // the safe stop's zero command
        CHECK(b.rig->deactivations() == 1);
    }
    // Through the runner, with the caller's words for the limit: status "failed".
    HoldingBench b(holds);
    Recording rec(b.layout, sample_count(1.0, b.dt));
    RunOptions ro;
    ro.max_held_samples = 10;
    ro.held_limit_hint = "the limit, said by the caller";
    const RunOutcome out = run_experiment(*b.rig, *b.controller, rec, 1.0, b.dt, ro);
    CHECK(out.reason == StopReason::held_limit);
    CHECK(out.status() == "failed");
    CHECK(out.timing.held_samples == 11);
    CHECK(out.timing.samples == 151);
    CHECK_THAT(out.error,
               Catch::EndsWith("rows so far were held (not measured): more than the limit, said by the caller"));
}

TEST_CASE("without a limit (max_held_samples -1) held rows are counted and the run completes", "[loop][held]") {
    std::set<long> holds;
    for (long k = 1; k < 200; ++k) holds.insert(k);
    HoldingBench b(holds);
    Recording rec(b.layout, sample_count(0.5, b.dt));
    RunOptions ro;
    const RunOutcome out = run_experiment(*b.rig, *b.controller, rec, 0.5, b.dt, ro);
    CHECK(out.status() == "completed");
    CHECK(out.timing.held_samples == 199);
    CHECK(rec.held_rows() == 199);
}
