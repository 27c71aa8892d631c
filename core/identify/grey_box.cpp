#include "core/identify/grey_box.hpp"

#include <ceres/ceres.h>
#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <mutex>

#include "core/control/checks.hpp"
#include "core/control/errors.hpp"
#include "core/identify/model_simulation_impl.hpp"

namespace fulcrum::core {

namespace {

using identify_detail::SensitivityRhs;

// The core never prints: Ceres logs through glog (to stderr before InitGoogleLogging), so its
// messages below FATAL are silenced once; everything it says reaches the caller in the result.
void quiet_ceres() {
    static std::once_flag once;
    std::call_once(once, [] { FLAGS_minloglevel = google::GLOG_FATAL; });
}

Sensitivity constant(double v, int D) {
    Sensitivity s(v);
    s.derivatives().setZero(D);
    return s;
}

// One segment of one experiment: samples k0 .. k1, its residuals (k1 - k0 + 1) x outputs,
// parameter blocks z (the estimated parameters, log or linear) and, when free, the segment's
// start state.
struct Estimated {
    std::size_t index;  // into plant.parameters()
    bool log;
    std::vector<std::size_t> tied;  // also set to this value
};

class SegmentResiduals final : public ceres::CostFunction {
public:
    SegmentResiduals(const Plant& plant, const Experiment& e, const LoopModel& loop, const SimulationOptions& sim,
                     const std::vector<double>& base, const std::vector<Estimated>& est, Eigen::Index k0,
                     Eigen::Index k1, bool free_x0, const Eigen::VectorXd& fixed_x0, const std::vector<double>& weights,
                     const std::vector<bool>& wrapped)
        : plant_(plant),
          e_(e),
          loop_(loop),
          sim_(sim),
          base_(base),
          est_(est),
          k0_(k0),
          k1_(k1),
          free_x0_(free_x0),
          fixed_x0_(fixed_x0),
          weights_(weights),
          wrapped_(wrapped) {
        // A held row (not measured) has no residuals: slot_ -1; the measured rows, in order.
        slot_.assign(static_cast<std::size_t>(k1 - k0 + 1), -1);
        Eigen::Index measured = 0;
        for (Eigen::Index k = k0; k <= k1; ++k)
            if (e.measured(k)) slot_[static_cast<std::size_t>(k - k0)] = measured++;
        set_num_residuals(static_cast<int>(measured * static_cast<Eigen::Index>(e.outputs.size())));
        mutable_parameter_block_sizes()->push_back(static_cast<int>(est.size()));
        if (free_x0) mutable_parameter_block_sizes()->push_back(static_cast<int>(plant.n()));
    }

    bool Evaluate(double const* const* params, double* residuals, double** jacobians) const override {
        const int p = static_cast<int>(est_.size());
        const int n = static_cast<int>(plant_.n());
        const int D = p + (free_x0_ ? n : 0);
        std::vector<Sensitivity> theta;
        theta.reserve(base_.size());
        for (double v : base_) theta.push_back(constant(v, D));
        for (int j = 0; j < p; ++j) {
            const double z = params[0][j];
            const double v = est_[static_cast<std::size_t>(j)].log ? std::exp(z) : z;
            Sensitivity& t = theta[est_[static_cast<std::size_t>(j)].index];
            t.value() = v;
            t.derivatives()(j) = est_[static_cast<std::size_t>(j)].log ? v : 1.0;  // d theta / dz
            for (std::size_t tie : est_[static_cast<std::size_t>(j)].tied) theta[tie] = t;
        }
        std::vector<Sensitivity> x;
        for (int i = 0; i < n; ++i) {
            x.push_back(constant(free_x0_ ? params[1][i] : fixed_x0_(i), D));
            if (free_x0_) x.back().derivatives()(p + i) = 1.0;
        }
        const std::size_t m = e_.outputs.size();
        double* J0 = jacobians ? jacobians[0] : nullptr;
        double* J1 = jacobians && free_x0_ ? jacobians[1] : nullptr;
        const SensitivityRhs rhs{plant_, theta.data()};
        const bool ok = identify_detail::simulate<Sensitivity>(
            rhs, plant_, e_, loop_, sim_, k0_, k1_, x, [&](Eigen::Index k, const std::vector<Sensitivity>& xs) {
                const Eigen::Index slot = slot_[static_cast<std::size_t>(k - k0_)];
                if (slot < 0) return;  // held: the model runs on, nothing is compared
                for (std::size_t j = 0; j < m; ++j) {
                    const std::size_t s = static_cast<std::size_t>(e_.outputs[j]);
                    const std::size_t row = static_cast<std::size_t>(slot) * m + j;
                    double r = xs[s].value() - e_.y(k, static_cast<Eigen::Index>(j));
                    if (wrapped_[s]) r = wrap_pi(r);
                    const double w = weights_[s];
                    residuals[row] = w * r;
                    const auto& d = xs[s].derivatives();
                    const bool has = d.size() == D;
                    if (J0)
                        for (int c = 0; c < p; ++c)
                            J0[row * static_cast<std::size_t>(p) + static_cast<std::size_t>(c)] = has ? w * d(c) : 0.0;
                    if (J1)
                        for (int c = 0; c < n; ++c)
                            J1[row * static_cast<std::size_t>(n) + static_cast<std::size_t>(c)] =
                                has ? w * d(p + c) : 0.0;
                }
            });
        return ok;
    }

    Eigen::Index rows() const { return num_residuals(); }
    const Experiment& experiment() const { return e_; }
    Eigen::Index k0() const { return k0_; }

private:
    const Plant& plant_;
    const Experiment& e_;
    const LoopModel& loop_;
    SimulationOptions sim_;
    const std::vector<double>& base_;
    const std::vector<Estimated>& est_;
    Eigen::Index k0_, k1_;
    bool free_x0_;
    Eigen::VectorXd fixed_x0_;
    const std::vector<double>& weights_;
    const std::vector<bool>& wrapped_;
    std::vector<Eigen::Index> slot_;  // per sample k0 .. k1: its row of residuals, -1 when held
};

class Progress final : public ceres::IterationCallback {
public:
    Progress(const GreyBoxOptions& o, GreyBoxResult& r) : o_(o), r_(r) {}
    ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
        if (s.iteration == 0 && !r_.cost.empty()) return ceres::SOLVER_CONTINUE;
        if (s.step_is_successful || s.iteration == 0) r_.cost.push_back(s.cost);
        r_.iterations = s.iteration;
        GreyBoxIteration it{s.iteration, s.cost, s.gradient_max_norm, s.step_norm};
        if (!cancelled(o_.simulation) && (!o_.on_iteration || o_.on_iteration(it))) return ceres::SOLVER_CONTINUE;
        r_.cancelled = true;
        return ceres::SOLVER_ABORT;
    }

private:
    const GreyBoxOptions& o_;
    GreyBoxResult& r_;
};

std::string names_of(const std::vector<std::string>& names) {
    std::string out;
    for (std::size_t i = 0; i < names.size(); ++i)
        out += (i == 0 ? "" : i + 1 == names.size() ? " and " : ", ") + names[i];
    return out;
}

// The guesses resolved against the plant's parameters: indices, log form, ties, and the
// report's entries; throws ValueError / NonFiniteError naming "estimate.<name>[.initial|.tied]".
void resolve_guesses(const Plant& plant, const std::vector<ParameterGuess>& guesses,
                     const std::vector<PlantParameter>& params, const std::vector<std::string>& known,
                     std::vector<Estimated>& est, GreyBoxResult& result) {
    std::unique_ptr<Plant> probe = plant.clone();
    for (const ParameterGuess& g : guesses) {
        const std::string field = "estimate." + g.name;
        const auto it = std::find(known.begin(), known.end(), g.name);
        if (it == known.end())
            throw ValueError(field,
                             "unknown " + plant.id() + " parameter \"" + g.name + "\"; known: " + names_of(known));
        const std::size_t idx = static_cast<std::size_t>(it - known.begin());
        for (const Estimated& e : est) {
            if (e.index == idx) throw ValueError(field, g.name + " is named twice");
            if (std::find(e.tied.begin(), e.tied.end(), idx) != e.tied.end())
                throw ValueError(field,
                                 g.name + " is tied to " + known[e.index] + " and cannot be estimated on its own too");
        }
        if (!std::isfinite(g.initial))
            throw NonFiniteError(field + ".initial", "the initial guess of " + g.name + " is not a finite number");
        if (std::isnan(g.min) || std::isnan(g.max) || !(g.min < g.max))
            throw ValueError(field, "the bounds of " + g.name + " are [" + format_number(g.min) + ", " +
                                        format_number(g.max) + "]: min must be below max");
        if (g.initial < g.min || g.initial > g.max)
            throw ValueError(field + ".initial", "the initial guess " + format_number(g.initial) + " of " + g.name +
                                                     " is outside its bounds [" + format_number(g.min) + ", " +
                                                     format_number(g.max) + "]");
        try {
            probe->set_parameter(g.name, g.initial);
        } catch (const Error& e) {
            throw ValueError(field + ".initial", std::string(e.what()));
        }
        // Log form for a positive guess unless a negative lower bound says it may cross zero.
        const bool log = g.initial > 0.0 && (g.min >= 0.0 || g.min == -std::numeric_limits<double>::infinity());
        std::vector<std::size_t> tied;
        for (const std::string& t : g.tied) {
            const auto ti = std::find(known.begin(), known.end(), t);
            if (ti == known.end())
                throw ValueError(field + ".tied", "unknown " + plant.id() + " parameter \"" + t + "\" tied to " +
                                                      g.name + "; known: " + names_of(known));
            const std::size_t tidx = static_cast<std::size_t>(ti - known.begin());
            if (tidx == idx) throw ValueError(field + ".tied", g.name + " is tied to itself");
            try {
                probe->set_parameter(t, g.initial);
            } catch (const Error& e) {
                throw ValueError(field + ".tied", t + " cannot take " + g.name + "'s value: " + e.what());
            }
            tied.push_back(tidx);
        }
        est.push_back({idx, log, tied});
        EstimatedParameter ep;
        ep.name = g.name;
        ep.tied = g.tied;
        ep.unit = params[idx].unit;
        ep.initial = g.initial;
        ep.min = g.min;
        ep.max = g.max;
        ep.log = log;
        result.parameters.push_back(ep);
    }
    for (const Estimated& a : est)
        for (std::size_t t : a.tied)
            for (const Estimated& b : est)
                if (b.index == t)
                    throw ValueError("estimate." + known[t], known[t] + " is estimated and tied to " + known[a.index] +
                                                                 " at once: name it in one place");
}

// The result of a search cancelled (GreyBoxOptions::simulation.cancel) before it ended: the
// parameters at z, no statistics (they would need more model evaluations).
GreyBoxResult cancelled_at(GreyBoxResult result, const std::vector<double>& z) {
    for (std::size_t j = 0; j < result.parameters.size() && j < z.size(); ++j) {
        EstimatedParameter& ep = result.parameters[j];
        ep.value = ep.log ? std::exp(z[j]) : z[j];
    }
    result.cancelled = true;
    result.converged = false;
    result.termination = "cancelled";
    result.correlation =
        Eigen::MatrixXd::Constant(static_cast<Eigen::Index>(z.size()), static_cast<Eigen::Index>(z.size()),
                                  std::numeric_limits<double>::quiet_NaN());
    result.warnings.push_back("cancelled before the search ended: the estimate so far, without standard errors");
    return result;
}

}  // namespace

void check_guesses(const Plant& plant, const std::vector<ParameterGuess>& guesses) {
    const std::vector<PlantParameter> params = plant.parameters();
    std::vector<std::string> known;
    for (const auto& p : params) known.push_back(p.name);
    std::vector<Estimated> est;
    GreyBoxResult result;
    resolve_guesses(plant, guesses, params, known, est, result);
}

GreyBoxResult estimate_grey_box(const Plant& plant, const std::vector<Experiment>& experiments, const LoopModel& loop,
                                const std::vector<ParameterGuess>& guesses, const GreyBoxOptions& options) {
    quiet_ceres();
    const std::string unsupported = plant.sensitivity_unsupported();
    if (!unsupported.empty()) throw ValueError("plant", "cannot estimate parameters: " + unsupported);
    if (experiments.empty()) throw ValueError("data", "no experiment to estimate from");
    const Eigen::Index n = plant.n();
    for (const Experiment& e : experiments) {
        check_experiment(e, n, loop);
        check_substeps(e, options.simulation);
    }
    if (guesses.empty()) throw ValueError("estimate", "nothing to estimate: name at least one parameter");
    if (!(options.segment_s >= 0.0) || !std::isfinite(options.segment_s))
        throw ValueError("segment_s", "segment_s must be 0 (one segment) or a positive length in seconds");
    if (options.state_weights.size() != 0 && options.state_weights.size() != n)
        throw DimensionError("output_weights", "one weight per state is needed");

    // ---- the parameters: names, guesses, bounds, log form
    const std::vector<PlantParameter> params = plant.parameters();
    std::vector<double> base;
    std::vector<std::string> known;
    for (const auto& p : params) {
        base.push_back(p.value);
        known.push_back(p.name);
    }
    std::vector<Estimated> est;
    GreyBoxResult result;
    resolve_guesses(plant, guesses, params, known, est, result);
    const int p = static_cast<int>(est.size());
    const int D = p + (options.estimate_x0 || options.segment_s > 0 ? static_cast<int>(n) : 0);
    if (D > kMaxSensitivities)
        throw ValueError("estimate", std::to_string(p) + " parameters and " + std::to_string(D - p) +
                                         " start states are more directions than the " +
                                         std::to_string(kMaxSensitivities) +
                                         " a fit follows; estimate fewer parameters");

    std::vector<double> weights(static_cast<std::size_t>(n), 1.0);
    for (Eigen::Index i = 0; i < options.state_weights.size(); ++i) {
        if (!(options.state_weights(i) > 0.0) || !std::isfinite(options.state_weights(i)))
            throw ValueError("output_weights", "output weights must be positive and finite");
        weights[static_cast<std::size_t>(i)] = options.state_weights(i);
    }
    std::vector<bool> wrapped(static_cast<std::size_t>(n), false);
    for (Eigen::Index w : plant.facts().wrapped_states) wrapped[static_cast<std::size_t>(w)] = true;

    // ---- the problem: z, then the segments with their start states
    std::vector<double> z(static_cast<std::size_t>(p));
    for (int j = 0; j < p; ++j)
        z[static_cast<std::size_t>(j)] =
            est[static_cast<std::size_t>(j)].log ? std::log(guesses[j].initial) : guesses[j].initial;
    ceres::Problem::Options popt;
    popt.cost_function_ownership = ceres::TAKE_OWNERSHIP;
    ceres::Problem problem(popt);
    std::vector<std::unique_ptr<std::vector<double>>> starts;  // stable addresses for Ceres
    struct Block {
        SegmentResiduals* cost;
        double* x0;  // null: fixed
        std::size_t experiment;
    };
    std::vector<Block> blocks;
    for (std::size_t ei = 0; ei < experiments.size(); ++ei) {
        const Experiment& e = experiments[ei];
        const Eigen::Index N = e.t.size();
        Eigen::Index L = N;
        if (options.segment_s > 0.0) {
            const double dt = (e.t(N - 1) - e.t(0)) / static_cast<double>(N - 1);
            L = static_cast<Eigen::Index>(std::llround(options.segment_s / dt));
            if (L < 2)
                throw ValueError("segment_s", "segments of " + format_number(options.segment_s) +
                                                  " s are shorter than 2 samples of " + e.name + " (" +
                                                  format_number(dt) + " s each)");
        }
        for (Eigen::Index k0 = 0; k0 < N; k0 += L) {
            const Eigen::Index k1 = std::min(N - 1, k0 + L - 1);
            if (k1 - k0 < 1 && k0 > 0) break;  // a last single sample joins nothing: left out
            Eigen::Index measured = 0;
            for (Eigen::Index k = k0; k <= k1; ++k) measured += e.measured(k) ? 1 : 0;
            if (measured == 0) continue;  // every row held: nothing to fit its start to
            const bool free = k0 > 0 || options.estimate_x0;
            // Later segments start from the data at k0 (start_state_from_data).
            const Eigen::VectorXd guess = k0 > 0 ? start_state_from_data(plant, e, k0) : e.x0;
            auto* cost = new SegmentResiduals(plant, e, loop, options.simulation, base, est, k0, k1, free, guess,
                                              weights, wrapped);
            double* x0 = nullptr;
            if (free) {
                starts.push_back(std::make_unique<std::vector<double>>(guess.data(), guess.data() + n));
                x0 = starts.back()->data();
                problem.AddResidualBlock(cost, nullptr, z.data(), x0);
            } else {
                problem.AddResidualBlock(cost, nullptr, z.data());
            }
            blocks.push_back({cost, x0, ei});
        }
    }
    for (int j = 0; j < p; ++j) {
        const ParameterGuess& g = guesses[static_cast<std::size_t>(j)];
        const bool log = est[static_cast<std::size_t>(j)].log;
        if (std::isfinite(g.min) && (!log || g.min > 0.0))
            problem.SetParameterLowerBound(z.data(), j, log ? std::log(g.min) : g.min);
        if (std::isfinite(g.max)) problem.SetParameterUpperBound(z.data(), j, log ? std::log(g.max) : g.max);
    }

    // The model must run from the guesses: an open-loop simulation of an unstable plant does not.
    for (const Block& b : blocks) {
        std::vector<double> r(static_cast<std::size_t>(b.cost->rows()));
        const double* ps[2] = {z.data(), b.x0};
        if (!b.cost->Evaluate(ps, r.data(), nullptr)) {
            if (cancelled(options.simulation)) return cancelled_at(std::move(result), z);
            const Experiment& e = experiments[b.experiment];
            throw ValueError("estimate",
                             "the model diverges on " + e.name + " from t = " + format_number(e.t(b.cost->k0())) +
                                 " s with the initial guesses" +
                                 (loop.closed ? std::string(": check the guesses and the gain")
                                              : std::string(": an open-loop unstable plant needs \"loop\": \"closed\" "
                                                            "(the recorded gain in the model) or shorter segments "
                                                            "(\"segment_s\", multiple shooting)")));
        }
    }

    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_SCHUR;
    so.minimizer_progress_to_stdout = false;
    so.logging_type = ceres::SILENT;
    so.num_threads = 2;
    so.function_tolerance = options.function_tolerance;
    so.parameter_tolerance = options.parameter_tolerance;
    so.gradient_tolerance = 1e-14;
    ceres::Solver::Summary summary;
    // The start states first, with the parameters held at their guesses: a segment's velocity
    // guess is rough, and fitting it alone keeps the joint search from chasing it.
    if (!starts.empty()) {
        problem.SetParameterBlockConstant(z.data());
        so.max_num_iterations = 50;
        ceres::Solve(so, &problem, &summary);
        if (cancelled(options.simulation)) return cancelled_at(std::move(result), z);
        problem.SetParameterBlockVariable(z.data());
    }
    Progress progress(options, result);
    so.callbacks.push_back(&progress);
    so.update_state_every_iteration = false;
    so.max_num_iterations = options.max_iterations;
    ceres::Solve(so, &problem, &summary);
    result.termination = summary.message;
    result.converged = summary.termination_type == ceres::CONVERGENCE;
    // Cancelled inside a model evaluation: Ceres saw the evaluation fail (a failed step, or
    // FAILURE at its first); the estimate is z as it stands, without statistics.
    if (cancelled(options.simulation)) return cancelled_at(std::move(result), z);
    if (summary.termination_type == ceres::FAILURE)
        throw ValueError("estimate", "the search failed: " + summary.message);

    // ---- the estimate and its statistics
    for (int j = 0; j < p; ++j) {
        EstimatedParameter& ep = result.parameters[static_cast<std::size_t>(j)];
        const double zj = z[static_cast<std::size_t>(j)];
        ep.value = ep.log ? std::exp(zj) : zj;
        const auto near = [&](double bound) {
            if (!std::isfinite(bound) || (ep.log && bound <= 0.0)) return false;
            const double b = ep.log ? std::log(bound) : bound;
            return std::abs(zj - b) <= 1e-6 * std::max(1.0, std::abs(b));
        };
        if (near(ep.min)) ep.at_bound = "min";
        if (near(ep.max)) ep.at_bound = "max";
    }
    result.residuals = 0;
    result.unknowns = p;
    for (const Block& b : blocks) {
        result.residuals += b.cost->rows();
        if (b.x0) result.unknowns += n;
    }
    result.ssr = 2.0 * summary.final_cost;
    const Eigen::Index dof = result.residuals - result.unknowns;
    result.sigma =
        dof > 0 ? std::sqrt(result.ssr / static_cast<double>(dof)) : std::numeric_limits<double>::quiet_NaN();
    for (std::size_t ei = 0; ei < experiments.size(); ++ei) {
        bool found = false;
        for (const Block& b : blocks)
            if (b.experiment == ei && b.cost->k0() == 0) {
                result.x0.push_back(b.x0 ? Eigen::Map<const Eigen::VectorXd>(b.x0, n).eval() : experiments[ei].x0);
                found = true;
            }
        // A first segment whose rows are all held has no block: its start stays the guess.
        if (!found) result.x0.push_back(experiments[ei].x0);
    }

    // The parameters' information with the start states eliminated, block by block, at z.
    const auto information = [&](const std::vector<double>& zz) {
        Eigen::MatrixXd M = Eigen::MatrixXd::Zero(p, p);
        for (const Block& b : blocks) {
            const Eigen::Index R = b.cost->rows();
            std::vector<double> r(static_cast<std::size_t>(R));
            Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> Jt(R, p), Jx(R, b.x0 ? n : 0);
            const double* ps[2] = {zz.data(), b.x0};
            double* js[2] = {Jt.data(), b.x0 ? Jx.data() : nullptr};
            if (!b.cost->Evaluate(ps, r.data(), js)) return Eigen::MatrixXd(Eigen::MatrixXd::Constant(p, p, NAN));
            const Eigen::MatrixXd JtJ = Jt.transpose() * Jt;
            if (b.x0) {
                const Eigen::MatrixXd JxJx = Jx.transpose() * Jx;
                const Eigen::MatrixXd JxJt = Jx.transpose() * Jt;
                M += JtJ - JxJt.transpose() * JxJx.completeOrthogonalDecomposition().solve(JxJt);
            } else {
                M += JtJ;
            }
        }
        return M;
    };
    // dead: parameters the outputs do not depend on; trade: those of a (numerically) singular
    // direction; rcond of the information scaled to unit diagonal.
    struct Diagnosis {
        std::vector<std::string> dead, trade;
        double rcond = 0.0;
    };
    const auto diagnose = [&](const Eigen::MatrixXd& M) {
        Diagnosis d;
        if (!M.allFinite()) return d;
        const double diag_max = M.diagonal().maxCoeff();
        Eigen::VectorXd scale(p);
        for (int j = 0; j < p; ++j) {
            if (!(M(j, j) > 1e-20 * std::max(diag_max, 1e-300)))
                d.dead.push_back(result.parameters[static_cast<std::size_t>(j)].name);
            scale(j) = M(j, j) > 0 ? 1.0 / std::sqrt(M(j, j)) : 0.0;
        }
        if (!d.dead.empty()) return d;
        const Eigen::MatrixXd Ms = scale.asDiagonal() * M * scale.asDiagonal();
        Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(Ms);
        const Eigen::VectorXd lam = eig.eigenvalues();
        d.rcond = lam(p - 1) > 0 ? std::max(0.0, lam(0)) / lam(p - 1) : 0.0;
        if (d.rcond < 1e-10) {
            const Eigen::VectorXd v = eig.eigenvectors().col(0);
            for (int j = 0; j < p; ++j)
                if (std::abs(v(j)) > 0.25) d.trade.push_back(result.parameters[static_cast<std::size_t>(j)].name);
        }
        return d;
    };
    const Diagnosis at_estimate = diagnose(information(z));
    result.reciprocal_condition = at_estimate.rcond;
    if (!at_estimate.dead.empty() || !at_estimate.trade.empty()) {
        result.identifiable = false;
        // A parameter that trades off with others can run along the valley until its own effect
        // vanishes (a log parameter towards 0): the guesses' information names the trade.
        std::vector<double> z_initial(static_cast<std::size_t>(p));
        for (int j = 0; j < p; ++j) {
            const double g = guesses[static_cast<std::size_t>(j)].initial;
            z_initial[static_cast<std::size_t>(j)] = est[static_cast<std::size_t>(j)].log ? std::log(g) : g;
        }
        const Diagnosis at_guess = at_estimate.trade.empty() ? diagnose(information(z_initial)) : at_estimate;
        if (!at_guess.trade.empty())
            result.not_identifiable = names_of(at_guess.trade) +
                                      " trade off: the data fix only a combination of them "
                                      "(the scaled information's reciprocal condition number is " +
                                      format_number(at_guess.rcond) +
                                      "); estimate fewer of them, tie them, or excite the "
                                      "plant differently";
        else result.not_identifiable = "the outputs do not depend on " + names_of(at_estimate.dead) + " in these data";
    }

    result.correlation = Eigen::MatrixXd::Constant(p, p, std::numeric_limits<double>::quiet_NaN());
    if (result.identifiable) {
        ceres::Covariance::Options co;
        co.num_threads = 2;
        ceres::Covariance covariance(co);
        const std::vector<std::pair<const double*, const double*>> want = {{z.data(), z.data()}};
        Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> C(p, p);
        if (!covariance.Compute(want, &problem) || !covariance.GetCovarianceBlock(z.data(), z.data(), C.data())) {
            result.identifiable = false;
            result.not_identifiable = "the Jacobian is rank deficient at the estimate (ceres::Covariance)";
        } else {
            C *= result.sigma * result.sigma;
            for (int j = 0; j < p; ++j) {
                EstimatedParameter& ep = result.parameters[static_cast<std::size_t>(j)];
                const double se_z = std::sqrt(std::max(0.0, C(j, j)));
                if (ep.at_bound.empty()) ep.std_error = ep.log ? ep.value * se_z : se_z;
                for (int k = 0; k < p; ++k) result.correlation(j, k) = C(j, k) / std::sqrt(C(j, j) * C(k, k));
            }
            for (int j = 0; j < p; ++j)
                for (int k = j + 1; k < p; ++k)
                    if (std::abs(result.correlation(j, k)) > 0.95)
                        result.warnings.push_back(result.parameters[static_cast<std::size_t>(j)].name + " and " +
                                                  result.parameters[static_cast<std::size_t>(k)].name +
                                                  " are correlated " +
                                                  format_number(std::round(result.correlation(j, k) * 1000) / 1000) +
                                                  ": the data barely tell them apart");
        }
    }
    for (const EstimatedParameter& ep : result.parameters)
        if (!ep.at_bound.empty())
            result.warnings.push_back(ep.name + " ended at its " + (ep.at_bound == "min" ? "lower" : "upper") +
                                      " bound " + format_number(ep.at_bound == "min" ? ep.min : ep.max) +
                                      ": no standard error is given; widen the bound or fix the parameter");
    if (!result.converged && !result.cancelled)
        result.warnings.push_back("the search stopped before converging: " + summary.message);
    return result;
}

}  // namespace fulcrum::core
