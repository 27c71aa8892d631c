#include "core/identify/experiment.hpp"

#include <algorithm>
#include <cmath>

#include "core/control/errors.hpp"
#include "core/control/checks.hpp"

namespace fulcrum::core {

namespace {
std::string num(double v) { return format_number(v); }
}  // namespace

void check_experiment(const Experiment& e, Eigen::Index n, const LoopModel& loop) {
    const std::string at = e.name.empty() ? std::string("data") : e.name;
    const Eigen::Index N = e.t.size();
    if (N < 2) throw ValueError(at + ".t", at + " has " + std::to_string(N) + " samples; a fit needs at least 2");
    for (Eigen::Index k = 0; k < N; ++k) {
        if (!std::isfinite(e.t(k))) throw NonFiniteError(at + ".t", at + ": time at sample " + std::to_string(k) + " is not a finite number");
        if (k > 0 && !(e.t(k) > e.t(k - 1)))
            throw ValueError(at + ".t", at + ": time is not increasing at sample " + std::to_string(k) + " (" + num(e.t(k - 1)) +
                                            " s, then " + num(e.t(k)) + " s)");
    }
    if (!loop.closed && e.u.size() != N)
        throw DimensionError(at + ".u", at + ": " + std::to_string(e.u.size()) + " input samples for " + std::to_string(N) + " times");
    if (loop.closed && e.excitation.size() != 0 && e.excitation.size() != N)
        throw DimensionError(at + ".excitation", at + ": " + std::to_string(e.excitation.size()) + " excitation samples for " +
                                                     std::to_string(N) + " times");
    for (Eigen::Index k = 0; k < e.u.size(); ++k)
        if (!std::isfinite(e.u(k))) throw NonFiniteError(at + ".u", at + ": the input at sample " + std::to_string(k) + " is not a finite number");
    for (Eigen::Index k = 0; k < e.excitation.size(); ++k)
        if (!std::isfinite(e.excitation(k)))
            throw NonFiniteError(at + ".excitation", at + ": the excitation at sample " + std::to_string(k) + " is not a finite number");
    if (e.outputs.empty()) throw ValueError(at + ".outputs", at + ": no output to compare");
    for (std::size_t j = 0; j < e.outputs.size(); ++j) {
        if (e.outputs[j] < 0 || e.outputs[j] >= n)
            throw ValueError(at + ".outputs", at + ": output " + std::to_string(j) + " is state " + std::to_string(e.outputs[j]) +
                                                  " of a " + std::to_string(n) + "-state plant");
        if (std::count(e.outputs.begin(), e.outputs.end(), e.outputs[j]) > 1)
            throw ValueError(at + ".outputs", at + ": state " + std::to_string(e.outputs[j]) + " is given as an output twice");
    }
    if (e.y.rows() != N || e.y.cols() != static_cast<Eigen::Index>(e.outputs.size()))
        throw DimensionError(at + ".y", at + ": the outputs are " + std::to_string(e.y.rows()) + " x " + std::to_string(e.y.cols()) +
                                            ", expected " + std::to_string(N) + " x " + std::to_string(e.outputs.size()));
    for (Eigen::Index k = 0; k < N; ++k)
        for (Eigen::Index j = 0; j < e.y.cols(); ++j)
            if (!std::isfinite(e.y(k, j)))
                throw NonFiniteError(at + ".y", at + ": output " + std::to_string(j) + " at sample " + std::to_string(k) +
                                                    " (t = " + num(e.t(k)) + " s) is not a finite number");
    if (e.x0.size() != n)
        throw DimensionError(at + ".x0", at + ": the start state has " + std::to_string(e.x0.size()) + " entries, the plant " +
                                             std::to_string(n) + " states");
    if (!e.x0.allFinite()) throw NonFiniteError(at + ".x0", at + ": the start state is not finite");
    if (loop.closed) {
        if (loop.K.rows() != 1 || loop.K.cols() != n)
            throw DimensionError("loop.K", "the closed loop's K is " + std::to_string(loop.K.rows()) + " x " +
                                               std::to_string(loop.K.cols()) + ", expected 1 x " + std::to_string(n));
        if (!loop.K.allFinite()) throw NonFiniteError("loop.K", "the closed loop's K is not finite");
    }
}

}  // namespace fulcrum::core
