// Speed of the control-design core. Run: build/bench/core_bench
// Targets (README): lqr at n = 4 well under 20 us on the 2-core CI machine.
#include <benchmark/benchmark.h>

#include <random>

#include "core/control/discretize.hpp"
#include "core/control/lqr.hpp"
#include "core/control/place.hpp"
#include "core/control/riccati.hpp"

namespace {

using namespace fulcrum::core;

// Seesaw of seed 000, eq. (35), as recomputed in shared/reference/seed-values.json.
Eigen::MatrixXd seesaw_A() {
    Eigen::MatrixXd A(4, 4);
    A << 0, 0, 1, 0, 0, 0, 0, 1, -2.32832278481, -9.16179493671, -14.0156285129, 0, -18.6265822785, 5.18564050633,
        -3.23064813974, 0;
    return A;
}
Eigen::MatrixXd seesaw_B() {
    Eigen::MatrixXd B(4, 1);
    B << 0, 0, 1.47134829953, 0.339150587676;
    return B;
}

Eigen::MatrixXd random(Eigen::Index r, Eigen::Index c, unsigned seed) {
    std::mt19937 gen(seed);
    std::normal_distribution<double> d;
    Eigen::MatrixXd M(r, c);
    for (Eigen::Index i = 0; i < M.size(); ++i) M.data()[i] = d(gen);
    return M;
}

void BM_lqr_seesaw_n4(benchmark::State& state) {
    const auto A = seesaw_A(), B = seesaw_B();
    const Eigen::MatrixXd Q = Eigen::Vector4d(2000, 6000, 0, 0).asDiagonal();
    const Eigen::MatrixXd R = Eigen::MatrixXd::Constant(1, 1, 10);
    for (auto _ : state) benchmark::DoNotOptimize(lqr(A, B, Q, R));
}
BENCHMARK(BM_lqr_seesaw_n4)->Unit(benchmark::kMicrosecond);

void BM_care_slicot_seesaw_n4(benchmark::State& state) {
    const auto A = seesaw_A(), B = seesaw_B();
    const Eigen::MatrixXd Q = Eigen::Vector4d(2000, 6000, 0, 0).asDiagonal();
    const Eigen::MatrixXd R = Eigen::MatrixXd::Constant(1, 1, 10);
    for (auto _ : state) benchmark::DoNotOptimize(care_slicot(A, B, Q, R));
}
BENCHMARK(BM_care_slicot_seesaw_n4)->Unit(benchmark::kMicrosecond);

void BM_lqr_random_n10_m2(benchmark::State& state) {
    const auto A = random(10, 10, 1), B = random(10, 2, 2);
    const Eigen::MatrixXd Q = Eigen::MatrixXd::Identity(10, 10), R = Eigen::MatrixXd::Identity(2, 2);
    for (auto _ : state) benchmark::DoNotOptimize(lqr(A, B, Q, R));
}
BENCHMARK(BM_lqr_random_n10_m2)->Unit(benchmark::kMicrosecond);

void BM_dlqr_seesaw_n4(benchmark::State& state) {
    const auto d = c2d(StateSpace(seesaw_A(), seesaw_B()), 1e-3);
    const Eigen::MatrixXd Q = Eigen::Vector4d(2000, 6000, 0, 0).asDiagonal();
    const Eigen::MatrixXd R = Eigen::MatrixXd::Constant(1, 1, 10);
    for (auto _ : state) benchmark::DoNotOptimize(dlqr(d.A, d.B, Q, R));
}
BENCHMARK(BM_dlqr_seesaw_n4)->Unit(benchmark::kMicrosecond);

void BM_place_seesaw_n4(benchmark::State& state) {
    const auto A = seesaw_A(), B = seesaw_B();
    const std::vector<std::complex<double>> poles = {-13.5729, -7, {-1.7025, 1.1532}, {-1.7025, -1.1532}};
    for (auto _ : state) benchmark::DoNotOptimize(place(A, B, poles));
}
BENCHMARK(BM_place_seesaw_n4)->Unit(benchmark::kMicrosecond);

void BM_place_random_n4_m2(benchmark::State& state) {
    const auto A = random(4, 4, 3), B = random(4, 2, 4);
    const std::vector<std::complex<double>> poles = {-1, -2, {-3, 1}, {-3, -1}};
    for (auto _ : state) benchmark::DoNotOptimize(place(A, B, poles));
}
BENCHMARK(BM_place_random_n4_m2)->Unit(benchmark::kMicrosecond);

void BM_c2d_zoh_n4(benchmark::State& state) {
    const StateSpace sys(seesaw_A(), seesaw_B());
    for (auto _ : state) benchmark::DoNotOptimize(c2d(sys, 1e-3));
}
BENCHMARK(BM_c2d_zoh_n4)->Unit(benchmark::kMicrosecond);

}  // namespace
