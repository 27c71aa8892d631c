#include "core/identify/model_simulation.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/constants.hpp"
#include "core/control/checks.hpp"
#include "core/control/errors.hpp"
#include "core/identify/model_simulation_impl.hpp"

namespace fulcrum::core {

namespace {
double substeps_needed(double dt_s, const SimulationOptions& options) {
    return std::ceil(dt_s / options.max_step_s - 1e-9);
}
}  // namespace

int substeps(double dt_s, const SimulationOptions& options) {
    const double cap = static_cast<double>(
        std::min<std::int64_t>(std::max<std::int64_t>(1, options.max_substeps), std::numeric_limits<int>::max()));
    const double s = substeps_needed(dt_s, options);
    return s >= cap ? static_cast<int>(cap) : std::max(1, static_cast<int>(s));
}

void check_substeps(const Experiment& e, const SimulationOptions& options) {
    const Eigen::Index N = e.t.size();
    Eigen::Index worst = -1;
    double worst_dt = 0.0;
    for (Eigen::Index k = 0; k + 1 < N; ++k) {
        const double dt = e.t(k + 1) - e.t(k);
        if (dt > worst_dt) {
            worst_dt = dt;
            worst = k;
        }
    }
    if (worst < 0) return;
    const double needed = substeps_needed(worst_dt, options);
    if (needed <= static_cast<double>(options.max_substeps)) return;
    throw ValueError(e.name + ".t",
                     e.name + ": t jumps " + format_number(worst_dt) + " s between rows " + std::to_string(worst) +
                         " and " + std::to_string(worst + 1) + ", which needs " + format_number(needed) +
                         " substeps of max_step_s " + format_number(options.max_step_s) + " s; at most " +
                         std::to_string(options.max_substeps) +
                         " a sample (limit max_substeps_per_sample): cut the run at the gap, resample it, or "
                         "raise options.max_step_s");
}

void unwrap_in_place(Eigen::Ref<Eigen::VectorXd> a) {
    double offset = 0.0;
    for (Eigen::Index k = 1; k < a.size(); ++k) {
        const double raw = a(k) + offset;
        const double jump = wrap_pi(raw - a(k - 1));
        offset += (a(k - 1) + jump) - raw;
        a(k) = a(k - 1) + jump;
    }
}

SimulatedOutputs simulate_outputs(const Plant& plant, const Experiment& e, const LoopModel& loop,
                                  const SimulationOptions& options) {
    check_experiment(e, plant.n(), loop);
    check_substeps(e, options);
    const Eigen::Index N = e.t.size();
    SimulatedOutputs out;
    out.y = Eigen::MatrixXd::Constant(N, static_cast<Eigen::Index>(e.outputs.size()),
                                      std::numeric_limits<double>::quiet_NaN());
    std::vector<double> x(e.x0.data(), e.x0.data() + e.x0.size());
    identify_detail::DoubleRhs rhs(plant);
    const bool ok = identify_detail::simulate<double>(
        rhs, plant, e, loop, options, 0, N - 1, x, [&](Eigen::Index k, const std::vector<double>& xs) {
            for (std::size_t j = 0; j < e.outputs.size(); ++j)
                out.y(k, static_cast<Eigen::Index>(j)) = xs[static_cast<std::size_t>(e.outputs[j])];
            out.finite = k + 1;
        });
    if (!ok && cancelled(options)) throw SimulationCancelled();
    // The plant wraps its angles after each step; the comparison is on continuous series.
    for (Eigen::Index w : plant.facts().wrapped_states)
        for (std::size_t j = 0; j < e.outputs.size(); ++j)
            if (e.outputs[j] == w && out.finite > 1)
                unwrap_in_place(out.y.col(static_cast<Eigen::Index>(j)).head(out.finite));
    return out;
}

}  // namespace fulcrum::core
