// Speed of grey-box identification (core/identify): a 4-parameter QUBE fit, b_r, b_p, the motor
// constant k_m (k_t tied to it) and the arm inertia J_r, on 20 s of 1 kHz data (20,001 samples
// of both encoders, quantized to 2048 counts a turn, plus 0.002 rad of sensor noise) from guesses
// off by a factor 2-2.5, the start state estimated with them. Counters: the iterations, the
// largest relative error of the four estimates against the truth, and the residual count.
// Its own program (it takes a few seconds a fit): build/bench/identify_bench.
#include <benchmark/benchmark.h>

#include <cmath>

#include "core/identify/grey_box.hpp"
#include "core/plants/qube.hpp"
#include "support/synthetic_qube.hpp"

namespace {

using namespace fulcrum::core;

void BM_identify_qube_4_parameters_20s_1khz(benchmark::State& state) {
    const Qube truth;
    fulcrum::test::SyntheticQube o;
    o.duration_s = 20.0;
    o.dt_s = 0.001;
    o.noise_rad = 0.002;
    const Experiment e = fulcrum::test::synthetic_qube(truth, o);
    const QubeParams& p = truth.params();
    std::vector<ParameterGuess> g(4);
    g[0].name = "b_r";
    g[0].initial = 2.5 * p.b_r;
    g[1].name = "b_p";
    g[1].initial = 0.4 * p.b_p;
    g[2].name = "k_m";
    g[2].initial = 2.0 * p.k_m;
    g[2].tied = {"k_t"};
    g[3].name = "J_r";
    g[3].initial = 0.5 * p.J_r;
    const double truths[] = {p.b_r, p.b_p, p.k_m, p.J_r};
    LoopModel open;
    GreyBoxOptions options;
    options.estimate_x0 = true;
    GreyBoxResult r;
    for (auto _ : state) {
        r = estimate_grey_box(truth, {e}, open, g, options);
        benchmark::DoNotOptimize(r.cost.data());
    }
    double worst = 0.0;
    for (int j = 0; j < 4; ++j) worst = std::max(worst, std::abs(r.parameters[static_cast<std::size_t>(j)].value / truths[j] - 1.0));
    if (!r.converged || !r.identifiable) state.SkipWithError(("the fit did not converge: " + r.termination).c_str());
    state.counters["iterations"] = r.iterations;
    state.counters["worst_rel_error"] = worst;
    state.counters["residuals"] = static_cast<double>(r.residuals);
}
BENCHMARK(BM_identify_qube_4_parameters_20s_1khz)->Unit(benchmark::kSecond)->Iterations(3);

}  // namespace
