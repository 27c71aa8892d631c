#pragma once
// Synthetic QUBE experiments with known parameters, for the identification tests and bench:
// the pendulum hanging (stable open loop), the arm driven by seed 003 section 4.2's kind of
// input (a square plus a sine), the truth integrated by this file's own RK4 at 0.1 ms
// (tests/support/plant_steps.hpp), sampled, quantized to the QUBE's 2048 counts a turn (unless
// told not to) and optionally given white Gaussian sensor noise.
#include <Eigen/Dense>
#include <cmath>
#include <cstdint>
#include <random>

#include "core/constants.hpp"
#include "core/identify/experiment.hpp"
#include "core/plants/plant.hpp"
#include "support/plant_steps.hpp"

namespace fulcrum::test {

struct SyntheticQube {
    double duration_s = 10.0;
    double dt_s = 0.002;      // sample time
    double substep_s = 1e-4;  // the truth's integration step
    double noise_rad = 0.0;   // sensor noise standard deviation, on top of the quantization
    bool quantize = true;     // false: the truth's angles as they are (a model at the same RK4 step fits exactly)
    std::uint64_t seed = 1;
};

// 1 V square at 0.4 Hz plus 0.6 V sine at 1.3 Hz [V].
inline double synthetic_input(double t) {
    const double square = std::fmod(t, 2.5) < 1.25 ? 1.0 : -1.0;
    return square + 0.6 * std::sin(2.0 * kPi * 1.3 * t);
}

inline core::Experiment synthetic_qube(const core::Plant& truth, const SyntheticQube& o) {
    const Eigen::Index N = static_cast<Eigen::Index>(std::llround(o.duration_s / o.dt_s)) + 1;
    const int sub = static_cast<int>(std::llround(o.dt_s / o.substep_s));
    const double q = truth.quantization_steps()(0);
    std::mt19937_64 rng(o.seed);
    std::normal_distribution<double> noise(0.0, 1.0);
    core::Experiment e;
    e.name = "synthetic";
    e.t.resize(N);
    e.u.resize(N);
    e.outputs = {0, 1};
    e.y.resize(N, 2);
    Eigen::VectorXd x(4);
    x << 0.0, kPi, 0.0, 0.0;  // hanging, at rest
    for (Eigen::Index k = 0; k < N; ++k) {
        e.t(k) = static_cast<double>(k) * o.dt_s;
        e.u(k) = synthetic_input(e.t(k));
        for (int j = 0; j < 2; ++j) {
            double m = o.quantize ? std::round(x(j) / q) * q : x(j);
            if (o.noise_rad > 0) m += o.noise_rad * noise(rng);
            e.y(k, j) = j == 1 ? core::wrap_pi(m) : m;
        }
        for (int s = 0; s < sub; ++s) x = rk4_step(truth, x, e.u(k), o.substep_s);
    }
    e.x0 = Eigen::Vector4d(e.y(0, 0), e.y(0, 1), 0.0, 0.0);
    return e;
}

}  // namespace fulcrum::test
