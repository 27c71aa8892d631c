#include "core/identify/model_simulation.hpp"

#include <cmath>
#include <limits>

#include "core/constants.hpp"
#include "core/identify/model_simulation_impl.hpp"

namespace fulcrum::core {

int substeps(double dt_s, const SimulationOptions& options) {
    return std::max(1, static_cast<int>(std::ceil(dt_s / options.max_step_s - 1e-9)));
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
    const Eigen::Index N = e.t.size();
    SimulatedOutputs out;
    out.y = Eigen::MatrixXd::Constant(N, static_cast<Eigen::Index>(e.outputs.size()), std::numeric_limits<double>::quiet_NaN());
    std::vector<double> x(e.x0.data(), e.x0.data() + e.x0.size());
    identify_detail::DoubleRhs rhs(plant);
    identify_detail::simulate<double>(rhs, plant, e, loop, options, 0, N - 1, x, [&](Eigen::Index k, const std::vector<double>& xs) {
        for (std::size_t j = 0; j < e.outputs.size(); ++j)
            out.y(k, static_cast<Eigen::Index>(j)) = xs[static_cast<std::size_t>(e.outputs[j])];
        out.finite = k + 1;
    });
    // The plant wraps its angles after each step; the comparison is on continuous series.
    for (Eigen::Index w : plant.facts().wrapped_states)
        for (std::size_t j = 0; j < e.outputs.size(); ++j)
            if (e.outputs[j] == w && out.finite > 1) unwrap_in_place(out.y.col(static_cast<Eigen::Index>(j)).head(out.finite));
    return out;
}

}  // namespace fulcrum::core
