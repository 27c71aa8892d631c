// The runtime's performance targets (README, "Performance"), measured in-process:
//   - a 600 s seesaw run at 1 kHz (examples/seesaw_run.json with duration_s = 600: nonlinear,
//     RK4, encoders, high-pass estimate, LQR1 designed from the spec, metrics), split into
//     prepare_run / the Recording / run_experiment / summarize; the whole `fulcrum simulate`
//     process of the same run must stay <= 100 ms (measured outside, see README)
//   - the CSV writer on that run's 600,001 rows (target >= 1,000,000 rows/s through the
//     server, so the writer alone must be well above it)
//   - WallClock lateness at 1 kHz over 2,000 samples, sleeping only vs sleeping to 50 us
//     before each deadline and spinning the rest (p50 / p99 / max, microseconds)
// Run: build/bench/core_bench --benchmark_filter='runtime|csv|wallclock'
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "core/runtime/clock.hpp"
#include "core/runtime/csv_writer.hpp"
#include "core/runtime/recording.hpp"
#include "core/runtime/runner.hpp"
#include "requests/metrics_json.hpp"
#include "requests/run_request.hpp"

namespace {

using namespace fulcrum;
using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

// CPU time of the process (user + kernel: page faults count), ms. On a loaded machine the
// wall time of a phase says as much about the neighbours as about the code; this much less
// (a shared core still runs slower: compare builds interleaved, not across hours).
double cpu_ms() {
    timespec ts{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return 1e3 * static_cast<double>(ts.tv_sec) + 1e-6 * static_cast<double>(ts.tv_nsec);
}

// A phase's wall and CPU time, summed over the iterations.
struct Phase {
    double wall = 0, cpu = 0;
    Clock::time_point t0;
    double c0 = 0;
    void start() {
        t0 = Clock::now();
        c0 = cpu_ms();
    }
    void stop() {
        wall += ms_since(t0);
        cpu += cpu_ms() - c0;
    }
};

// examples/seesaw_run.json, as it is in the tree, 600 s long.
nlohmann::json seesaw_600s() {
    const std::string path = std::string(FULCRUM_SOURCE_DIR) + "/examples/seesaw_run.json";
    std::ifstream in(path);
    if (!in) throw std::runtime_error("cannot read " + path);
    nlohmann::json spec = nlohmann::json::parse(in);
    spec["duration_s"] = 600;
    return spec;
}

void BM_runtime_seesaw_600s_phases(benchmark::State& state) {
    const nlohmann::json spec = seesaw_600s();
    Phase prepare, alloc, loop, summarize;
    for (auto _ : state) {
        const auto t0 = Clock::now();
        prepare.start();
        requests::PreparedRun run = requests::prepare_run(spec);
        prepare.stop();
        alloc.start();
        core::Recording rec(run.layout, run.samples());
        alloc.stop();
        loop.start();
        const core::RunOutcome out = core::run_experiment(*run.rig, *run.controller, rec, run.duration_s, run.dt_s,
                                                          run.options);
        loop.stop();
        summarize.start();
        const nlohmann::json result = requests::summarize(run, rec);
        summarize.stop();
        state.SetIterationTime(ms_since(t0) / 1e3);
        if (out.status() != "completed") state.SkipWithError(out.error.c_str());
        // The number the seed tests pin (LQR1 from the seed start): a faster loop must not move it.
        const double t_b = result.at("metrics").at("balance_time_s").get<double>();
        if (std::abs(t_b - 1.849) > 1e-9) state.SkipWithError("balance time moved from 1.849 s");
    }
    const auto avg = benchmark::Counter::kAvgIterations;
    for (const auto& [name, p] : {std::pair<const char*, const Phase*>{"prepare", &prepare}, {"recording", &alloc},
                                  {"loop", &loop}, {"summarize", &summarize}}) {
        state.counters[std::string(name) + "_ms"] = benchmark::Counter(p->wall, avg);
        state.counters[std::string(name) + "_cpu_ms"] = benchmark::Counter(p->cpu, avg);
    }
}
BENCHMARK(BM_runtime_seesaw_600s_phases)->UseManualTime()->Unit(benchmark::kMillisecond)->MinTime(2.0);

// What summarize spends its time on, on one recorded 600 s run: the signals copied column by
// column from the row-major recording (as requests::summarize does: each copy reads every
// cache line of the 62 MB), the same columns in one pass over the rows, and the metrics block
// on the copied signals.
void BM_runtime_summarize_parts(benchmark::State& state) {
    const nlohmann::json spec = seesaw_600s();
    requests::PreparedRun run = requests::prepare_run(spec);
    core::Recording rec(run.layout, run.samples());
    core::run_experiment(*run.rig, *run.controller, rec, run.duration_s, run.dt_s, run.options);
    const auto names = run.plant->state_names();
    const Eigen::Index n = run.plant->n();
    const std::int64_t N = rec.rows();
    Phase strided, one_pass, metrics, whole;
    for (auto _ : state) {
        strided.start();
        {
            std::map<std::string, Eigen::VectorXd> signals;
            for (Eigen::Index i = 0; i < n; ++i) signals[names[static_cast<std::size_t>(i)]] = rec.state(i);
            signals["u"] = rec.input(0);
            const Eigen::VectorXd t = rec.time();
            benchmark::DoNotOptimize(t.data());
        }
        strided.stop();
        one_pass.start();
        Eigen::VectorXd t(N);
        std::vector<Eigen::VectorXd> cols(static_cast<std::size_t>(n + 1), Eigen::VectorXd(N));
        const std::size_t w = rec.width(), u_col = rec.layout().input_col(0);
        for (std::int64_t k = 0; k < N; ++k) {
            const double* row = rec.row(k);
            t(k) = row[0];
            for (Eigen::Index i = 0; i < n; ++i) cols[static_cast<std::size_t>(i)](k) = row[1 + i];
            cols[static_cast<std::size_t>(n)](k) = row[u_col];
        }
        benchmark::DoNotOptimize(w);
        std::map<std::string, Eigen::VectorXd> signals;
        for (Eigen::Index i = 0; i < n; ++i)
            signals[names[static_cast<std::size_t>(i)]] = std::move(cols[static_cast<std::size_t>(i)]);
        signals["u"] = std::move(cols[static_cast<std::size_t>(n)]);
        one_pass.stop();
        metrics.start();
        const nlohmann::json m = requests::run_metrics_json(t, signals, run.signal, run.metrics);
        benchmark::DoNotOptimize(m.size());
        metrics.stop();
        whole.start();
        const nlohmann::json r = requests::summarize(run, rec);
        benchmark::DoNotOptimize(r.size());
        whole.stop();
    }
    const auto avg = benchmark::Counter::kAvgIterations;
    for (const auto& [name, p] : {std::pair<const char*, const Phase*>{"strided_copies", &strided},
                                  {"one_pass_copy", &one_pass}, {"metrics_json", &metrics}, {"summarize", &whole}}) {
        state.counters[std::string(name) + "_ms"] = benchmark::Counter(p->wall, avg);
        state.counters[std::string(name) + "_cpu_ms"] = benchmark::Counter(p->cpu, avg);
    }
}
BENCHMARK(BM_runtime_summarize_parts)->Unit(benchmark::kMillisecond)->MinTime(2.0);

// The one CSV writer on the rows of a real 600 s run, 2,000 rows a call (what the server's
// samples.csv does with ~200-row pieces, with the buffer reused as the server reuses it).
void BM_csv_writer_seesaw_600s(benchmark::State& state) {
    const nlohmann::json spec = seesaw_600s();
    requests::PreparedRun run = requests::prepare_run(spec);
    core::Recording rec(run.layout, run.samples());
    core::run_experiment(*run.rig, *run.controller, rec, run.duration_s, run.dt_s, run.options);
    const std::int64_t piece = state.range(0), n = rec.rows();
    std::string out;
    std::size_t bytes = 0;
    for (auto _ : state) {
        bytes = 0;
        out.clear();
        core::append_csv_header(out, rec.layout());
        for (std::int64_t k = 0; k < n; k += piece) {
            core::append_csv_rows(out, rec.layout(), rec.row(k), std::min(piece, n - k));
            bytes += out.size();
            benchmark::DoNotOptimize(out.data());
            out.clear();
        }
    }
    state.SetItemsProcessed(state.iterations() * n);  // items_per_second = rows/s
    state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) * static_cast<std::int64_t>(bytes));
}
BENCHMARK(BM_csv_writer_seesaw_600s)->Arg(200)->Arg(2000)->Unit(benchmark::kMillisecond);

// WallClock at 1 kHz: how late each wait_until ends, sleeping to the deadline (spin 0) or
// sleeping to 50 us before it and spinning (the machine's wake-up latency lands in the spin).
// Normal scheduling, no work between samples: the clock alone.
void BM_wallclock_lateness_1khz(benchmark::State& state) {
    const double spin_s = static_cast<double>(state.range(0)) * 1e-6;
    const std::size_t n = 2000;
    std::vector<double> late;
    late.reserve(n);
    for (auto _ : state) {
        late.clear();
        core::WallClock clock(spin_s);
        clock.start();
        for (std::size_t k = 1; k <= n; ++k) late.push_back(clock.wait_until(static_cast<double>(k) * 1e-3));
    }
    std::sort(late.begin(), late.end());
    const auto at = [&](double q) { return 1e6 * late[static_cast<std::size_t>(q * static_cast<double>(n - 1))]; };
    state.counters["spin_us"] = static_cast<double>(state.range(0));
    state.counters["late_p50_us"] = at(0.5);
    state.counters["late_p99_us"] = at(0.99);
    state.counters["late_max_us"] = 1e6 * late.back();
}
BENCHMARK(BM_wallclock_lateness_1khz)->Arg(0)->Arg(50)->Iterations(1)->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace
