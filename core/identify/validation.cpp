#include "core/identify/validation.hpp"

#include <cmath>

#include "core/constants.hpp"
#include "core/control/checks.hpp"
#include "core/control/errors.hpp"

namespace fulcrum::core {

namespace {

// The measured rows of e among its first `count` (every row when none is held).
std::vector<Eigen::Index> measured_rows_of(const Experiment& e, Eigen::Index count) {
    std::vector<Eigen::Index> rows;
    rows.reserve(static_cast<std::size_t>(count));
    for (Eigen::Index k = 0; k < count; ++k)
        if (e.measured(k)) rows.push_back(k);
    return rows;
}

Eigen::VectorXd pick(const Eigen::VectorXd& v, const std::vector<Eigen::Index>& rows) {
    Eigen::VectorXd out(static_cast<Eigen::Index>(rows.size()));
    for (std::size_t i = 0; i < rows.size(); ++i) out(static_cast<Eigen::Index>(i)) = v(rows[i]);
    return out;
}

// e.y with each held row given the measured row before it (what a rig repeats for a lost
// sample; the first measured one for held rows at the start), so a held row's value, whatever
// it is, neither enters a comparison nor moves the unwrapping of an angle onto another branch.
Eigen::MatrixXd measurements_of(const Experiment& e) {
    Eigen::MatrixXd y = e.y;
    if (e.held.empty()) return y;
    const Eigen::Index N = y.rows();
    Eigen::Index first = 0;
    while (first < N && !e.measured(first)) ++first;
    if (first == N) return y;  // nothing measured (check_experiment refuses it)
    for (Eigen::Index k = 0; k < first; ++k) y.row(k) = e.y.row(first);
    for (Eigen::Index k = first + 1; k < N; ++k)
        if (!e.measured(k)) y.row(k) = y.row(k - 1);
    return y;
}

}  // namespace

Validation validate_model(const Plant& plant, const Experiment& e, const LoopModel& loop,
                          const SimulationOptions& options) {
    const SimulatedOutputs sim = simulate_outputs(plant, e, loop, options);
    Validation v;
    v.measured = measurements_of(e);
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
        // Over the measured rows the model reached (held rows are not measurements).
        const std::vector<Eigen::Index> rows = measured_rows_of(e, sim.finite);
        if (rows.empty()) {
            f.mse = std::numeric_limits<double>::infinity();
            f.fit_percent = f.fit_percent_seed003 =
                Metric::undefined(sim.finite == 0 ? "the model diverged at the start"
                                                  : "the model diverged before the first measured sample");
        } else {
            const Eigen::VectorXd y = pick(v.measured.col(c), rows), y_hat = pick(v.simulated.col(c), rows);
            f.mse = mse(y, y_hat);
            f.fit_percent = fit_percent(y, y_hat, FitNormalization::matlab);
            f.fit_percent_seed003 = fit_percent(y, y_hat, FitNormalization::seed003);
        }
        v.outputs.push_back(f);
    }
    return v;
}

namespace {

// The window's output errors for start x0 at its measured rows, flattened; false when the
// model diverges in it. The wrapped outputs compared on the measured branch, as validate_model does.
bool window_residuals(const Plant& plant, const Experiment& w, const Eigen::MatrixXd& measured,
                      const std::vector<Eigen::Index>& rows, const std::vector<bool>& wrapped, const LoopModel& loop,
                      const SimulationOptions& options, const Eigen::VectorXd& x0, Eigen::VectorXd& r) {
    Experiment e = w;
    e.x0 = x0;
    const SimulatedOutputs sim = simulate_outputs(plant, e, loop, options);
    const Eigen::Index N = w.t.size(), m = measured.cols(), R = static_cast<Eigen::Index>(rows.size());
    if (sim.finite < N) return false;
    r.resize(R * m);
    for (Eigen::Index c = 0; c < m; ++c) {
        double shift = 0.0;
        if (wrapped[static_cast<std::size_t>(c)])
            shift = 2.0 * kPi * std::round((measured(0, c) - sim.y(0, c)) / (2.0 * kPi));
        for (Eigen::Index i = 0; i < R; ++i) {
            const Eigen::Index k = rows[static_cast<std::size_t>(i)];
            r(c * R + i) = sim.y(k, c) + shift - measured(k, c);
        }
    }
    return r.allFinite();
}

}  // namespace

StartStateFit estimate_start_state(const Plant& plant, const Experiment& e, const LoopModel& loop,
                                   const SimulationOptions& options, double window_s) {
    const Eigen::Index n = plant.n();
    check_experiment(e, n, loop);
    Eigen::Index N = e.t.size();
    if (window_s > 0.0) {
        Eigen::Index k = 0;
        while (k < N && e.t(k) - e.t(0) <= window_s + 1e-12) ++k;
        N = std::max<Eigen::Index>(std::min<Eigen::Index>(e.t.size(), 2), k);
        // A window whose rows are all held reaches the first measured one.
        Eigen::Index first = 0;
        while (first < e.t.size() && !e.measured(first)) ++first;
        N = std::max<Eigen::Index>(N, std::min<Eigen::Index>(e.t.size(), first + 1));
    }
    Experiment w;
    w.name = e.name;
    w.t = e.t.head(N);
    if (e.u.size()) w.u = e.u.head(N);
    if (e.excitation.size()) w.excitation = e.excitation.head(N);
    w.outputs = e.outputs;
    w.y = e.y.topRows(N);
    if (!e.held.empty()) w.held.assign(e.held.begin(), e.held.begin() + N);
    Eigen::MatrixXd measured = measurements_of(w);
    const std::vector<Eigen::Index> rows = measured_rows_of(w, N);
    std::vector<bool> wrapped(e.outputs.size(), false);
    const auto facts = plant.facts();
    for (std::size_t j = 0; j < e.outputs.size(); ++j) {
        for (Eigen::Index s : facts.wrapped_states) wrapped[j] = wrapped[j] || s == e.outputs[j];
        if (wrapped[j]) unwrap_in_place(measured.col(static_cast<Eigen::Index>(j)));
    }
    StartStateFit fit;
    fit.x0 = e.x0;
    Eigen::VectorXd r, trial_r;
    if (!window_residuals(plant, w, measured, rows, wrapped, loop, options, fit.x0, r))
        throw ValueError("x0", e.name + ": the model diverges from its start state " + format_number(fit.x0(0)) +
                                   ", ... within the first " + format_number(w.t(N - 1) - w.t(0)) + " s");
    fit.cost_start = fit.cost = r.squaredNorm();
    double lambda = 1e-3;
    Eigen::MatrixXd J(r.size(), n);
    for (int it = 0; it < 50; ++it) {
        // Forward differences, a step relative to each state's size.
        for (Eigen::Index i = 0; i < n; ++i) {
            Eigen::VectorXd x = fit.x0;
            const double h = 1e-6 * std::max(1.0, std::abs(x(i)));
            x(i) += h;
            Eigen::VectorXd ri;
            if (!window_residuals(plant, w, measured, rows, wrapped, loop, options, x, ri)) {
                J.col(i).setZero();
                continue;
            }
            J.col(i) = (ri - r) / h;
        }
        const Eigen::MatrixXd JtJ = J.transpose() * J;
        const Eigen::VectorXd g = J.transpose() * r;
        bool improved = false;
        for (int tries = 0; tries < 12 && !improved; ++tries) {
            Eigen::MatrixXd A = JtJ;
            A.diagonal() +=
                lambda * JtJ.diagonal() + Eigen::VectorXd::Constant(n, 1e-12 * (1.0 + JtJ.diagonal().maxCoeff()));
            const Eigen::VectorXd dx = -A.ldlt().solve(g);
            const Eigen::VectorXd x = fit.x0 + dx;
            if (dx.allFinite() && window_residuals(plant, w, measured, rows, wrapped, loop, options, x, trial_r) &&
                trial_r.squaredNorm() < fit.cost) {
                const double before = fit.cost;
                fit.x0 = x;
                r = trial_r;
                fit.cost = r.squaredNorm();
                lambda = std::max(1e-9, lambda / 3.0);
                improved = true;
                fit.iterations = it + 1;
                if (before - fit.cost <= 1e-12 * before) return fit;
            } else {
                lambda *= 4.0;
            }
        }
        if (!improved) break;
    }
    return fit;
}

}  // namespace fulcrum::core
