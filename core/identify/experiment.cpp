#include "core/identify/experiment.hpp"

#include <algorithm>
#include <cmath>

#include "core/control/checks.hpp"
#include "core/control/errors.hpp"
#include "core/identify/model_simulation.hpp"
#include "core/plants/plant.hpp"

namespace fulcrum::core {

namespace {
std::string num(double v) { return format_number(v); }

// Output column `col` near sample k from the measured samples among k .. k + w: a least-squares
// quadratic y = a + b (t - t_k) + c (t - t_k)^2 (a line through 2 samples). A straight line's
// slope would be biased by the acceleration (half the velocity gained over the window, when a
// run starts from rest with its input on); the quadratic's b is not, to first order. Held rows
// are not samples of y: they are left out of the fit. value: a (fewer than 2 measured: the
// nearest measured sample's value); rate: b (0 then).
struct Local {
    double value = 0.0, rate = 0.0;
};
Local local_fit(const Experiment& e, Eigen::Index col, Eigen::Index k, Eigen::Index w, bool wrapped) {
    const Eigen::Index N = e.t.size();
    const Eigen::Index last = std::min<Eigen::Index>(N - 1, k + w);
    std::vector<Eigen::Index> rows;
    for (Eigen::Index i = k; i <= last; ++i)
        if (e.measured(i)) rows.push_back(i);
    const Eigen::Index m = static_cast<Eigen::Index>(rows.size());
    Local out;
    if (m < 2) {
        // The nearest measured sample (check_experiment asks for 2 in the whole run).
        for (Eigen::Index d = 0; d < N; ++d) {
            if (k + d < N && e.measured(k + d)) return {e.y(k + d, col), 0.0};
            if (k - d >= 0 && e.measured(k - d)) return {e.y(k - d, col), 0.0};
        }
        return {e.y(k, col), 0.0};
    }
    Eigen::VectorXd y(m), tau(m);
    for (Eigen::Index i = 0; i < m; ++i) {
        y(i) = e.y(rows[static_cast<std::size_t>(i)], col);
        tau(i) = e.t(rows[static_cast<std::size_t>(i)]) - e.t(k);
    }
    if (wrapped) unwrap_in_place(y);
    Eigen::MatrixXd V(m, m >= 3 ? 3 : 2);
    V.col(0).setOnes();
    V.col(1) = tau;
    if (m >= 3) V.col(2) = tau.array().square();
    const Eigen::VectorXd c = V.colPivHouseholderQr().solve(y);
    out.value = c(0);
    out.rate = c(1);
    return out;
}
}  // namespace

Eigen::Index Experiment::measured_rows() const {
    if (held.empty()) return t.size();
    return static_cast<Eigen::Index>(std::count(held.begin(), held.end(), false));
}

Eigen::VectorXd start_state_from_data(const Plant& plant, const Experiment& e, Eigen::Index k) {
    const Eigen::Index n = plant.n();
    const auto names = plant.state_names();
    const auto facts = plant.facts();
    Eigen::VectorXd x = Eigen::VectorXd::Zero(n);
    for (std::size_t j = 0; j < e.outputs.size(); ++j) {
        const Eigen::Index s = e.outputs[j];
        const Eigen::Index col = static_cast<Eigen::Index>(j);
        const bool wrapped =
            std::find(facts.wrapped_states.begin(), facts.wrapped_states.end(), s) != facts.wrapped_states.end();
        const Local fit = local_fit(e, col, k, 20, wrapped);
        x(s) = e.measured(k) ? e.y(k, col) : fit.value;
        for (Eigen::Index v = 0; v < n; ++v)
            if (names[static_cast<std::size_t>(v)] == names[static_cast<std::size_t>(s)] + "_dot") x(v) = fit.rate;
    }
    return x;
}

void check_experiment(const Experiment& e, Eigen::Index n, const LoopModel& loop) {
    const std::string at = e.name.empty() ? std::string("data") : e.name;
    const Eigen::Index N = e.t.size();
    if (N < 2) throw ValueError(at + ".t", at + " has " + std::to_string(N) + " samples; a fit needs at least 2");
    for (Eigen::Index k = 0; k < N; ++k) {
        if (!std::isfinite(e.t(k)))
            throw NonFiniteError(at + ".t", at + ": time at sample " + std::to_string(k) + " is not a finite number");
        if (k > 0 && !(e.t(k) > e.t(k - 1)))
            throw ValueError(at + ".t", at + ": time is not increasing at sample " + std::to_string(k) + " (" +
                                            num(e.t(k - 1)) + " s, then " + num(e.t(k)) + " s)");
    }
    if (!loop.closed && e.u.size() != N)
        throw DimensionError(
            at + ".u", at + ": " + std::to_string(e.u.size()) + " input samples for " + std::to_string(N) + " times");
    if (loop.closed && e.excitation.size() != 0 && e.excitation.size() != N)
        throw DimensionError(at + ".excitation", at + ": " + std::to_string(e.excitation.size()) +
                                                     " excitation samples for " + std::to_string(N) + " times");
    for (Eigen::Index k = 0; k < e.u.size(); ++k)
        if (!std::isfinite(e.u(k)))
            throw NonFiniteError(at + ".u",
                                 at + ": the input at sample " + std::to_string(k) + " is not a finite number");
    for (Eigen::Index k = 0; k < e.excitation.size(); ++k)
        if (!std::isfinite(e.excitation(k)))
            throw NonFiniteError(at + ".excitation",
                                 at + ": the excitation at sample " + std::to_string(k) + " is not a finite number");
    if (e.outputs.empty()) throw ValueError(at + ".outputs", at + ": no output to compare");
    for (std::size_t j = 0; j < e.outputs.size(); ++j) {
        if (e.outputs[j] < 0 || e.outputs[j] >= n)
            throw ValueError(at + ".outputs", at + ": output " + std::to_string(j) + " is state " +
                                                  std::to_string(e.outputs[j]) + " of a " + std::to_string(n) +
                                                  "-state plant");
        if (std::count(e.outputs.begin(), e.outputs.end(), e.outputs[j]) > 1)
            throw ValueError(at + ".outputs",
                             at + ": state " + std::to_string(e.outputs[j]) + " is given as an output twice");
    }
    if (e.y.rows() != N || e.y.cols() != static_cast<Eigen::Index>(e.outputs.size()))
        throw DimensionError(at + ".y", at + ": the outputs are " + std::to_string(e.y.rows()) + " x " +
                                            std::to_string(e.y.cols()) + ", expected " + std::to_string(N) + " x " +
                                            std::to_string(e.outputs.size()));
    for (Eigen::Index k = 0; k < N; ++k)
        for (Eigen::Index j = 0; j < e.y.cols(); ++j)
            if (!std::isfinite(e.y(k, j)))
                throw NonFiniteError(at + ".y", at + ": output " + std::to_string(j) + " at sample " +
                                                    std::to_string(k) + " (t = " + num(e.t(k)) +
                                                    " s) is not a finite number");
    if (!e.held.empty() && static_cast<Eigen::Index>(e.held.size()) != N)
        throw DimensionError(at + ".held", at + ": " + std::to_string(e.held.size()) + " held marks for " +
                                               std::to_string(N) + " samples");
    if (e.measured_rows() < 2)
        throw ValueError(at + ".held", at + ": " + std::to_string(e.measured_rows()) + " of its " + std::to_string(N) +
                                           " samples were measured (the others are held: lost on the rig's line); a "
                                           "fit needs at least 2");
    if (e.x0.size() != n)
        throw DimensionError(at + ".x0", at + ": the start state has " + std::to_string(e.x0.size()) +
                                             " entries, the plant " + std::to_string(n) + " states");
    if (!e.x0.allFinite()) throw NonFiniteError(at + ".x0", at + ": the start state is not finite");
    if (loop.closed) {
        if (loop.K.rows() != 1 || loop.K.cols() != n)
            throw DimensionError("loop.K", "the closed loop's K is " + std::to_string(loop.K.rows()) + " x " +
                                               std::to_string(loop.K.cols()) + ", expected 1 x " + std::to_string(n));
        if (!loop.K.allFinite()) throw NonFiniteError("loop.K", "the closed loop's K is not finite");
    }
}

}  // namespace fulcrum::core
