#include "core/identify/validation.hpp"

#include <cmath>

#include "core/constants.hpp"

namespace fulcrum::core {

Validation validate_model(const Plant& plant, const Experiment& e, const LoopModel& loop, const SimulationOptions& options) {
    const SimulatedOutputs sim = simulate_outputs(plant, e, loop, options);
    Validation v;
    v.measured = e.y;
    v.simulated = sim.y;
    const Eigen::Index N = e.t.size();
    v.diverged = sim.finite < N;
    if (v.diverged) v.diverged_at_s = e.t(sim.finite);
    const auto names = plant.state_names();
    const auto units = plant.state_units();
    const auto facts = plant.facts();
    for (std::size_t j = 0; j < e.outputs.size(); ++j) {
        const Eigen::Index c = static_cast<Eigen::Index>(j);
        const Eigen::Index s = e.outputs[j];
        bool wrapped = false;
        for (Eigen::Index w : facts.wrapped_states) wrapped = wrapped || w == s;
        if (wrapped) {
            unwrap_in_place(v.measured.col(c));
            // The simulation starts from x0, measured from y(0): put it on the measured branch.
            if (sim.finite > 0) {
                const double shift = v.measured(0, c) - v.simulated(0, c);
                v.simulated.col(c).array() += 2.0 * kPi * std::round(shift / (2.0 * kPi));
            }
        }
        OutputFit f;
        f.output = names[static_cast<std::size_t>(s)];
        f.unit = units[static_cast<std::size_t>(s)];
        const Eigen::Index m = sim.finite;
        if (m == 0) {
            f.mse = std::numeric_limits<double>::infinity();
            f.fit_percent = f.fit_percent_seed003 = Metric::undefined("the model diverged at the start");
        } else {
            f.mse = mse(v.measured.col(c).head(m), v.simulated.col(c).head(m));
            f.fit_percent = fit_percent(v.measured.col(c).head(m), v.simulated.col(c).head(m), FitNormalization::matlab);
            f.fit_percent_seed003 = fit_percent(v.measured.col(c).head(m), v.simulated.col(c).head(m), FitNormalization::seed003);
        }
        v.outputs.push_back(f);
    }
    return v;
}

}  // namespace fulcrum::core
