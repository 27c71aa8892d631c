// Speed of the simulator. Target (README): a 20 s seesaw run at 1 kHz, nonlinear with RK4,
// in well under 5 ms.
#include <benchmark/benchmark.h>

#include <cmath>

#include "core/runtime/estimator.hpp"
#include "core/plants/plant_registry.hpp"
#include "core/runtime/runner.hpp"
#include "core/runtime/simulated_rig.hpp"

namespace {

using namespace fulcrum::core;

void BM_simulate_seesaw_20s_rk4_1khz(benchmark::State& state) {
    const auto plant = make_plant("seesaw");
    Eigen::MatrixXd K(1, 4);
    K << 126.099486343, -83.8043023467, 12.0913200261, -27.150934813;  // LQR1, seed 000 Table 4
    Eigen::VectorXd x0(4);
    x0 << -0.374, 12.16 * M_PI / 180, 0, 0;
    SimulatedRigConfig rc;
    rc.saturation_v = 6.0;
    StateFeedbackConfig c;
    c.K = K;
    c.x_op = Eigen::VectorXd::Zero(4);
    c.u_op = Eigen::VectorXd::Zero(1);
    const double dt = 1e-3;
    for (auto _ : state) {
        SimulatedRig rig(*plant, rc, x0, dt);
        auto ctl = make_state_feedback(c, make_high_pass(4, {0, 1}, {2, 3}, dt, 50.0), dt);
        Recording rec(rig.layout(), sample_count(20.0, dt));
        const RunOutcome r = run_experiment(rig, *ctl, rec, 20.0, dt, RunOptions{});
        benchmark::DoNotOptimize(rec.data());
        if (r.status() != "completed") state.SkipWithError(r.error.c_str());
    }
    state.counters["samples"] = 20001;
}
BENCHMARK(BM_simulate_seesaw_20s_rk4_1khz)->Unit(benchmark::kMillisecond);

}  // namespace
