#include "requests/analysis.hpp"

#include <cmath>
#include <limits>

#include "core/control/analysis.hpp"
#include "core/control/errors.hpp"
#include "core/control/frequency.hpp"
#include "core/control/loop_analysis.hpp"
#include "requests/design.hpp"
#include "requests/json_io.hpp"

namespace fulcrum::requests {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// The most samples of a preview series in the answer; the figures use every sample.
constexpr Eigen::Index kMaxPoints = 1000;

// A number, or null when it is not finite (JSON has no inf or NaN).
nlohmann::json num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }
nlohmann::json opt(const std::optional<double>& v) { return v ? num(*v) : nlohmann::json(nullptr); }
nlohmann::json pair(std::complex<double> p) {
    return nlohmann::json::array({num(p.real()), num(std::abs(p.imag()) < 1e-12 * std::abs(p) ? 0.0 : p.imag())});
}

nlohmann::json vec(const Eigen::VectorXd& v) {
    nlohmann::json out = nlohmann::json::array();
    for (Eigen::Index i = 0; i < v.size(); ++i) out.push_back(num(v(i)));
    return out;
}

// A state by name (one of ctx.states) or by 0-based index.
Eigen::Index state_of(const nlohmann::json& j, const std::vector<std::string>& states, const std::string& field) {
    std::string names;
    for (const auto& s : states) names += (names.empty() ? "" : ", ") + s;
    if (j.is_string()) {
        for (std::size_t i = 0; i < states.size(); ++i)
            if (states[i] == j.get<std::string>()) return static_cast<Eigen::Index>(i);
        throw RequestError(field, field + " \"" + j.get<std::string>().substr(0, 40) + "\" is not a state; the states are " +
                                      names, "value");
    }
    if (j.is_number()) {
        const double v = j.get<double>();
        check_range(v, field, {0.0, static_cast<double>(states.size()) - 1.0, false, false, true, ""});
        return static_cast<Eigen::Index>(v);
    }
    throw RequestError(field, field + " must be a state name (" + names + ") or its index, got " + json_type(j), "value");
}

// Every stride-th sample, and the last one, so a series has at most kMaxPoints + 1 samples.
std::vector<Eigen::Index> decimation(Eigen::Index N) {
    const Eigen::Index stride = std::max<Eigen::Index>(1, (N - 1 + kMaxPoints - 1) / kMaxPoints);
    std::vector<Eigen::Index> idx;
    for (Eigen::Index i = 0; i < N; i += stride) idx.push_back(i);
    if (idx.back() != N - 1) idx.push_back(N - 1);
    return idx;
}

// The input's figures a preview and a step share: the peak |u|, when, and the rig's limit.
template <class Figures>
void put_input_figures(nlohmann::json& j, const Figures& f) {
    j["peak_abs_u_v"] = num(f.peak_abs_u_v);
    j["peak_u_time_s"] = f.peak_u_time_s;
    j["saturation_v"] = opt(f.saturation_v);
    j["exceeds_saturation"] = f.exceeds_saturation;
}

nlohmann::json series(const Eigen::VectorXd& t, const Eigen::MatrixXd& x, const Eigen::MatrixXd& u,
                      const std::vector<std::string>& states) {
    const auto idx = decimation(t.size());
    nlohmann::json tj = nlohmann::json::array(), xj = nlohmann::json::object(), uj = nlohmann::json::array();
    for (auto i : idx) tj.push_back(t(i));
    for (Eigen::Index c = 0; c < x.cols(); ++c) {
        nlohmann::json col = nlohmann::json::array();
        for (auto i : idx) col.push_back(num(x(i, c)));
        xj[states[static_cast<std::size_t>(c)]] = std::move(col);
    }
    for (Eigen::Index c = 0; c < u.cols(); ++c) {
        nlohmann::json col = nlohmann::json::array();
        for (auto i : idx) col.push_back(num(u(i, c)));
        uj.push_back(std::move(col));
    }
    return {{"t", tj}, {"x", xj}, {"u", uj}, {"samples", t.size()}, {"points", idx.size()}};
}

nlohmann::json crossings(const std::vector<core::Crossing>& c) {
    nlohmann::json out = nlohmann::json::array();
    for (const auto& x : c)
        out.push_back({{"w_rad_s", x.w}, {"L", pair(x.L)}, {"magnitude_db", num(20.0 * std::log10(std::abs(x.L)))},
                       {"phase_deg", num(std::arg(x.L) * 180.0 / 3.14159265358979323846)}});
    return out;
}

nlohmann::json analysis_checked(const nlohmann::json& spec, const AnalysisContext& ctx, const Limits& limits) {
    const std::string F = "analysis";
    if (!spec.is_object())
        throw RequestError(F, "analysis must be an object ({} takes the defaults), got " + json_type(spec), "value");
    reject_unknown_keys(spec, {"x0", "saturation_v", "duration_s", "dt_s", "balanced_state", "band", "k_max", "step"}, F);
    const Eigen::Index n = ctx.A.rows(), m = ctx.B.cols();
    const bool discrete = ctx.Ts > 0.0;

    // The start state: given (in the state's units, like a run's x0), else the plant's default.
    std::optional<Eigen::VectorXd> x0;
    if (spec.contains("x0") && !spec["x0"].is_null()) {
        const Eigen::VectorXd v = vector_from_json(spec["x0"], F + ".x0", limits.max_states);
        if (v.size() != n)
            throw RequestError(F + ".x0", F + ".x0 has " + std::to_string(v.size()) + " entries but the model has n = " +
                                               std::to_string(n) + " states",
                               "dimension");
        for (Eigen::Index i = 0; i < n; ++i)
            if (!std::isfinite(v(i)))
                throw RequestError(index_field(F + ".x0", static_cast<std::size_t>(i)),
                                   index_field(F + ".x0", static_cast<std::size_t>(i)) + " must be finite", "non_finite");
        x0 = v;
    } else {
        x0 = ctx.default_x0;
    }
    std::optional<double> sat = ctx.default_saturation_v;
    if (spec.contains("saturation_v")) {
        if (spec["saturation_v"].is_null()) {
            sat.reset();
        } else {
            sat = number_in(spec, "saturation_v", 0.0, F + ".saturation_v", {0.0, kInf, true, false, false, " V"});
        }
    }
    const double duration = number_in(spec, "duration_s", 5.0, F + ".duration_s", {0.0, 60.0, true, false, false, " s"});
    const double dt = number_in(spec, "dt_s", 1e-3, F + ".dt_s", {0.0, 0.1, true, false, false, " s"});
    if (!discrete && duration / dt > 1e6)
        throw RequestError(F + ".dt_s", F + ".duration_s / " + F + ".dt_s is more than 1e6 samples; use a longer dt_s",
                           "too_large");
    const double band = number_in(spec, "band", 0.05, F + ".band", {0.0, kInf, true, false, false, ""});
    const double k_max = number_in(spec, "k_max", 10.0, F + ".k_max", {1.0, 1000.0, false, false, false, ""});
    const Eigen::Index balanced =
        spec.contains("balanced_state") ? state_of(spec["balanced_state"], ctx.states, F + ".balanced_state")
                                        : ctx.default_balanced;
    bool want_step = true;
    Eigen::Index step_state = 0;
    double step_size = 1.0;
    if (spec.contains("step")) {
        const auto& s = spec["step"];
        if (s.is_null()) {
            want_step = false;
        } else {
            require_object(s, F + ".step", " {\"state\": name or index, \"size\": number}, or null for none");
            reject_unknown_keys(s, {"state", "size"}, F + ".step");
            if (s.contains("state")) step_state = state_of(s["state"], ctx.states, F + ".step.state");
            step_size = number_in(s, "size", 1.0, F + ".step.size");
            if (step_size == 0.0) throw RequestError(F + ".step.size", F + ".step.size must not be 0", "value");
        }
    }

    nlohmann::json out;
    out["domain"] = discrete ? "discrete" : "continuous";
    out["Ts"] = ctx.Ts;
    out["loop"] = discrete ? "L(z) = K (zI - A)^-1 B at the plant input, z = e^(j w Ts)"
                           : "L(s) = K (sI - A)^-1 B at the plant input, s = j w";
    out["states"] = ctx.states;

    // Margins and Bode: one input.
    if (m == 1) {
        const core::Margins mg = core::loop_margins(ctx.A, ctx.B, ctx.K, ctx.Ts);
        out["margins"] = {{"gain_margin", num(mg.gain_margin)},
                          {"gain_margin_db", num(mg.gain_margin_db)},
                          {"phase_crossover_rad_s", num(mg.phase_crossover_rad_s)},
                          {"phase_margin_deg", num(mg.phase_margin_deg)},
                          {"gain_crossover_rad_s", num(mg.gain_crossover_rad_s)},
                          {"phase_crossings", crossings(mg.phase_crossings)},
                          {"gain_crossings", crossings(mg.gain_crossings)},
                          {"closed_loop_stable", mg.closed_loop_stable}};
        if (!std::isfinite(mg.gain_margin)) out["margins"]["gain_margin_reason"] = "no phase crossover: L never reaches -180 deg";
        if (!std::isfinite(mg.phase_margin_deg)) out["margins"]["phase_margin_reason"] = "no gain crossover: |L| never equals 1";
        const Eigen::VectorXd w = core::loop_frequency_grid(ctx.A, ctx.B, ctx.K, ctx.Ts);
        const core::Bode b = core::loop_bode(ctx.A, ctx.B, ctx.K, w, ctx.Ts);
        nlohmann::json wj = nlohmann::json::array(), mj = nlohmann::json::array(), pj = nlohmann::json::array();
        for (Eigen::Index i = 0; i < w.size(); ++i) {
            wj.push_back(w(i));
            mj.push_back(num(b.magnitude_db(i)));
            pj.push_back(num(b.phase_deg(i)));
        }
        out["bode"] = {{"w_rad_s", wj}, {"magnitude_db", mj}, {"phase_deg", pj}};
        if (discrete) out["bode"]["nyquist_rad_s"] = 3.14159265358979323846 / ctx.Ts;
    } else {
        out["margins"] = nullptr;
        out["bode"] = nullptr;
        out["margins_reason"] = "the margins and the Bode diagram are those of one loop: this design has m = " +
                                std::to_string(m) + " inputs";
    }

    const core::RootLocus rl = core::root_locus(ctx.A, ctx.B, ctx.K, ctx.Ts, k_max);
    nlohmann::json kj = nlohmann::json::array(), branches = nlohmann::json::array();
    for (Eigen::Index i = 0; i < rl.k.size(); ++i) kj.push_back(rl.k(i));
    for (Eigen::Index c = 0; c < rl.poles.cols(); ++c) {
        nlohmann::json br = nlohmann::json::array();
        for (Eigen::Index i = 0; i < rl.k.size(); ++i) br.push_back(pair(rl.poles(i, c)));
        branches.push_back(std::move(br));
    }
    nlohmann::json bc = nlohmann::json::array();
    for (const auto& [k, p] : rl.boundary_crossings) bc.push_back({{"k", k}, {"pole", pair(p)}});
    nlohmann::json design_poles = nlohmann::json::array();
    for (Eigen::Index c = 0; c < rl.poles.cols(); ++c) design_poles.push_back(pair(rl.poles(rl.design_index, c)));
    out["root_locus"] = {{"k", kj},           {"branches", branches}, {"design_index", rl.design_index},
                         {"k_max", k_max},    {"design_poles", design_poles}, {"boundary_crossings", bc},
                         {"plane", discrete ? "z" : "s"}};

    nlohmann::json dj = nlohmann::json::array();
    for (const auto& d : core::damp(core::poles(ctx.A - ctx.B * ctx.K), ctx.Ts))
        dj.push_back({{"pole", pair(d.pole)},
                      {"natural_frequency_rad_s", num(d.natural_frequency_rad_s)},
                      {"damping_ratio", num(d.damping_ratio)},
                      {"time_constant_s", num(d.time_constant_s)}});
    out["damping"] = dj;

    if (x0) {
        const Eigen::VectorXd dx = *x0 - (ctx.x_op.size() == n ? ctx.x_op : Eigen::VectorXd::Zero(n));
        const core::ClosedLoopPreview p =
            core::closed_loop_initial(ctx.A, ctx.B, ctx.K, dx, duration, dt, ctx.Ts, balanced, band, sat);
        const auto& f = p.figures;
        nlohmann::json pv = series(p.t, p.x, p.u, ctx.states);
        pv["x0"] = vec(*x0);
        pv["deviation"] = vec(dx);
        pv["duration_s"] = duration;
        pv["dt_s"] = discrete ? ctx.Ts : dt;
        pv["balanced_state"] = ctx.states[static_cast<std::size_t>(balanced)];
        pv["band"] = band;
        pv["balance_time_s"] = opt(f.balance_time_s);
        if (!f.balance_time_s) pv["balance_time_reason"] = f.balance_time_reason;
        pv["overshoot_percent"] = opt(f.overshoot_percent);
        if (!f.overshoot_percent) pv["overshoot_reason"] = f.overshoot_reason;
        put_input_figures(pv, f);
        out["preview"] = std::move(pv);
    } else {
        out["preview"] = nullptr;
        out["preview_reason"] = "no start state: give analysis.x0 (" + std::to_string(n) + " numbers)";
    }

    if (want_step) {
        const core::StepPreview s =
            core::closed_loop_step(ctx.A, ctx.B, ctx.K, duration, dt, ctx.Ts, step_state, step_size, sat);
        const auto& f = s.figures;
        nlohmann::json sj = series(s.t, s.x, s.u, ctx.states);
        sj["state"] = ctx.states[static_cast<std::size_t>(step_state)];
        sj["size"] = step_size;
        sj["final_value"] = num(f.final_value);
        sj["steady_state"] = num(f.steady_state);
        sj["overshoot_percent"] = opt(f.overshoot_percent);
        sj["settling_time_s"] = opt(f.settling_time_s);
        put_input_figures(sj, f);
        out["step"] = std::move(sj);
    } else {
        out["step"] = nullptr;
    }
    return out;
}

}  // namespace

nlohmann::json analysis_from_json(const nlohmann::json& spec, const AnalysisContext& ctx, const Limits& limits) {
    // The core names its own inputs ("x0", "k_max"); here they are the request's.
    try {
        return as_request_error([&] { return analysis_checked(spec, ctx, limits); });
    } catch (const RequestError& e) {
        const std::string& f = e.field();
        if (f.empty() || f.rfind("analysis", 0) == 0) throw;
        throw RequestError("analysis." + f, e.what(), e.kind());
    }
}

}  // namespace fulcrum::requests
