// core/runtime/safe_rig.hpp: what reaches the hardware (recorded by a RecordingRig in front of
// the simulated furuta) and when the layer stops a run.
#include "core/constants.hpp"
#include "core/runtime/safe_rig.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <memory>

#include "core/plants/furuta.hpp"
#include "core/runtime/control_loop.hpp"
#include "core/runtime/controller.hpp"
#include "core/runtime/estimator.hpp"
#include "core/runtime/recording.hpp"
#include "core/runtime/runner.hpp"
#include "core/runtime/simulated_rig.hpp"
#include "support/recording_rig.hpp"

using namespace fulcrum::core;
using fulcrum::test::RecordingRig;
using fulcrum::test::RigJournal;

namespace {

struct SafeBench {
    Furuta plant;
    std::shared_ptr<RigJournal> journal = std::make_shared<RigJournal>();
    std::unique_ptr<SafeRig> rig;
    explicit SafeBench(SafetyLimits limits, Eigen::Vector4d x0 = Eigen::Vector4d::Zero()) {
        SimulatedRigConfig rc;
        rc.saturation_v.reset();
        auto sim = std::make_unique<SimulatedRig>(plant, rc, x0, 0.001);
        rig = std::make_unique<SafeRig>(std::make_unique<RecordingRig>(std::move(sim), journal), limits);
    }
    double last_command() const {
        std::lock_guard<std::mutex> lock(journal->mutex);
        return journal->commands.back()(0);
    }
};

Eigen::VectorXd volts(double v) {
    Eigen::VectorXd u(1);
    u << v;
    return u;
}
}  // namespace

TEST_CASE("the safety layer clamps to the saturation and limits the slew, but a stop is never slowed",
          "[runtime][safety]") {
    SafetyLimits limits;
    limits.saturation_v = 5.0;
    limits.slew_v_per_s = 1000.0;  // 1 V per 1 ms sample
    SafeBench b(limits);
    REQUIRE(b.rig->configure() == RigStatus::ok);
    REQUIRE(b.rig->activate() == RigStatus::ok);
    REQUIRE(b.rig->write(0, 0.001, volts(12)) == RigStatus::ok);
    CHECK(b.last_command() == Approx(5.0));  // the first write has no previous value to slew from
    REQUIRE(b.rig->write(0.001, 0.001, volts(-12)) == RigStatus::ok);
    CHECK(b.last_command() == Approx(4.0));  // 5 V - 1 V/sample
    REQUIRE(b.rig->write(0.002, 0.001, volts(-12)) == RigStatus::ok);
    CHECK(b.last_command() == Approx(3.0));
    REQUIRE(b.rig->write(0.003, 0.001, volts(std::nan(""))) == RigStatus::ok);
    CHECK(b.last_command() == Approx(2.0));  // NaN is taken as 0 V, approached at the slew rate
    REQUIRE(b.rig->write(0.004, 0.001, volts(0.0)) == RigStatus::ok);
    CHECK(b.last_command() == 0.0);  // an explicit zero (the safe stop) is applied at once
    CHECK(b.rig->trip() == SafetyTrip::none);
}

TEST_CASE("leaving the envelope stops the run with the channel, its angle and the limit named, last command zero",
          "[runtime][safety]") {
    SafetyLimits limits;
    limits.saturation_v = 12.0;
    limits.envelope = {{"arm", -90 * fulcrum::kDegree, 90 * fulcrum::kDegree}, {"pendulum", -20 * fulcrum::kDegree, 20 * fulcrum::kDegree}};
    // No controller to speak of (K = 0): the pendulum falls from 5 deg and passes 20 deg.
    SafeBench b(limits, Eigen::Vector4d(0, 5 * fulcrum::kDegree, 0, 0));
    StateFeedbackConfig fc;
    fc.K = Eigen::RowVector4d::Zero();
    fc.x_op = Eigen::Vector4d::Zero();
    fc.u_op = Eigen::VectorXd::Zero(1);
    auto controller = make_state_feedback(fc, make_finite_difference(4, {0, 1}, {2, 3}, 0.001), 0.001);
    std::vector<Channel> states = {{"arm", "rad"}, {"pendulum", "rad"}, {"arm_dot", "rad/s"}, {"pendulum_dot", "rad/s"}};
    Recording rec(SampleLayout(states, b.rig->command_channels(), b.rig->measured_channels()), 5001);
    const RunOutcome out = run_experiment(*b.rig, *controller, rec, 5.0, 0.001, RunOptions{});
    CHECK(out.status() == "failed");
    CHECK(b.rig->trip() == SafetyTrip::envelope);
    CHECK_THAT(out.error, Catch::Contains("safety envelope: pendulum = 20.") && Catch::Contains("[-20.0, 20.0] deg"));
    // The run ended at the first sample past 20 deg: the stored pendulum angle is below it,
    // the next one was not stored, the rig's last command was zero and it was deactivated.
    REQUIRE(rec.rows() > 100);
    CHECK(std::abs(rec.row(rec.rows() - 1)[rec.layout().measurement_col(1)]) < 20 * fulcrum::kDegree);
    CHECK(rec.rows() < 5001);
    CHECK(b.last_command() == 0.0);
    CHECK(b.journal->deactivations == 1);
}

TEST_CASE("a safety limit on a channel the rig does not measure is refused", "[runtime][safety]") {
    SafetyLimits limits;
    limits.envelope = {{"arm_dot", -1, 1}};
    CHECK_THROWS_WITH(SafeBench(limits), Catch::Contains("arm_dot") && Catch::Contains("does not measure"));
    SafetyLimits bad;
    bad.saturation_v = 0;
    CHECK_THROWS_WITH(SafeBench(bad), Catch::Contains("saturation_v"));
}
