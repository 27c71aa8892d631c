#include "requests/run_request.hpp"

#include <cmath>

#include "core/control/errors.hpp"
#include "core/runtime/control_loop.hpp"
#include "core/runtime/csv_writer.hpp"
#include "core/runtime/simulated_rig.hpp"
#include "requests/checks_json.hpp"
#include "requests/controller_request.hpp"
#include "requests/design.hpp"
#include "requests/json_io.hpp"
#include "requests/plant_request.hpp"
#include "requests/rig_request.hpp"

namespace fulcrum::requests {

namespace {

// Metrics settings, checked before the run so a bad field fails first. The limit checks
// default to the plant's own (its "limits.<state>" success checks).
void metrics_from_json(const nlohmann::json& req, const core::Plant& plant, PreparedRun& run) {
    const nlohmann::json mj = req.value("metrics", nlohmann::json::object());
    if (!mj.is_object()) throw RequestError("metrics", "metrics must be an object", "value");
    reject_unknown_keys(mj, {"signal", "band", "window_s", "limits_deg"}, "metrics");
    run.metrics.band = number_in(mj, "band", 0.05, "metrics.band");
    run.metrics.window_s = number_in(mj, "window_s", 10.0, "metrics.window_s");
    if (mj.contains("limits_deg")) {
        if (!mj["limits_deg"].is_object())
            throw RequestError("metrics.limits_deg", "limits_deg must be an object like {\"arm\": 30}", "value");
        for (const auto& item : mj["limits_deg"].items())
            run.metrics.limits_deg[item.key()] = number_from_json(item.value(), "metrics.limits_deg." + item.key());
    } else {
        run.metrics.limits_deg = check_limits_deg(plant);
    }
    if (mj.contains("signal") && !mj["signal"].is_string())
        throw RequestError("metrics.signal", "metrics.signal must be a signal name", "value");
    run.signal = mj.contains("signal") ? mj["signal"].get<std::string>() : plant.balanced_signal();
    run.checks = plant.facts().checks;
}

void timing_from_json(const nlohmann::json& req, PreparedRun& run) {
    if (req.contains("realtime") && !req["realtime"].is_boolean())
        throw RequestError("realtime", "realtime must be true or false", "value");
    run.options.realtime = req.value("realtime", false);
    const double stop = number_in(req, "overrun_stop", 0, "overrun_stop");
    if (!(stop >= 0 && stop <= 1e9 && stop == std::floor(stop)))
        throw RequestError("overrun_stop", "overrun_stop must be a whole number of samples >= 0 (0: never stop)",
                           "value");
    run.options.overrun_stop = static_cast<int>(stop);
}

}  // namespace

std::int64_t PreparedRun::samples() const { return core::sample_count(duration_s, dt_s); }

PreparedRun prepare_run(const nlohmann::json& req) {
    if (!req.is_object()) throw RequestError("", "the run spec must be a JSON object", "value");
    reject_unknown_keys(req,
                        {"plant", "params", "parameter_set", "model", "integrator", "substeps", "rtol", "duration_s",
                         "dt_s", "x0", "controller", "actuator", "sensors", "seed", "disturbances", "metrics", "name",
                         "description", "realtime", "overrun_stop"},
                        "");
    PreparedRun run;
    run.plant = plant_from_json(req);
    const core::Plant& plant = *run.plant;

    run.duration_s = number_in(req, "duration_s", 20.0, "duration_s");
    if (!(run.duration_s > 0 && run.duration_s <= 3600))
        throw RequestError("duration_s", "duration_s must be > 0 and <= 3600 s, got " + std::to_string(run.duration_s),
                           "value");
    run.dt_s = number_in(req, "dt_s", 0.001, "dt_s");
    if (!(run.dt_s > 0 && run.dt_s <= 0.1))
        throw RequestError("dt_s", "dt_s must be > 0 and <= 0.1 s, got " + std::to_string(run.dt_s), "value");
    if (run.duration_s / run.dt_s > 2e7) throw RequestError("dt_s", "duration_s / dt_s is over 2e7 samples", "value");
    timing_from_json(req, run);

    const nlohmann::json c = req.value("controller", nlohmann::json::object());
    const Eigen::VectorXd x_op = operating_point_from_json(c.is_object() ? c : nlohmann::json::object(), plant);
    core::SimulatedRigConfig rc = rig_config_from_json(req, plant, x_op, Eigen::VectorXd::Zero(plant.m()));
    ControllerPlan plan = controller_from_json(c, plant, run.dt_s, rc.ideal_sensors);
    run.K = plan.K;
    run.design = plan.design;
    run.has_catch = plan.has_catch;
    run.controller = std::move(plan.controller);
    const Eigen::VectorXd x0 = x0_from_json(req, plant, x_op);
    try {
        auto rig = std::make_unique<core::SimulatedRig>(plant, rc, x0, run.dt_s);
        run.layout = rig->layout();
        run.rig = std::move(rig);
    } catch (const core::Error& e) {
        throw RequestError(e.field(), e.what(), error_kind(e));
    }
    metrics_from_json(req, plant, run);
    return run;
}

nlohmann::json timing_json(const core::RunTiming& t) {
    return {{"realtime", t.realtime},
            {"clock", t.clock},
            {"samples", t.samples},
            {"sched_fifo", t.fifo},
            {"overruns", t.overruns},
            {"max_consecutive_overruns", t.max_consecutive_overruns},
            {"lateness_p50_us", t.lateness_p50_us},
            {"lateness_p99_us", t.lateness_p99_us},
            {"lateness_max_us", t.lateness_max_us},
            {"wall_s", t.wall_s}};
}

nlohmann::json summarize(const PreparedRun& run, const core::Recording& rec) {
    const core::Plant& plant = *run.plant;
    const core::SampleLayout& layout = rec.layout();
    const auto names = plant.state_names();
    const Eigen::Index n = plant.n();
    const std::int64_t N = rec.rows();
    if (N == 0) throw RequestError("", "the run has no samples", "value");
    nlohmann::json out;
    if (!run.design.is_null()) out["design"] = run.design;
    std::map<std::string, Eigen::VectorXd> signals;
    for (Eigen::Index i = 0; i < n; ++i) signals[names[static_cast<std::size_t>(i)]] = rec.state(i);
    signals["u"] = rec.input(0);
    const Eigen::VectorXd t = rec.time();
    nlohmann::json metrics;
    try {
        metrics = run_metrics_json(t, signals, run.signal, run.metrics);
    } catch (const core::Error& e) {
        throw RequestError(e.field().empty() ? "metrics" : "metrics." + e.field(), e.what(), error_kind(e));
    }
    metrics["checks"] = evaluate_checks(run.checks, metrics);
    out["metrics"] = metrics;
    out["samples"] = N;
    out["plant"] = plant.id();
    out["states"] = names;
    out["K"] = to_json(run.K);
    std::vector<double> final_state(static_cast<std::size_t>(n));
    const double* last = rec.row(N - 1);
    for (Eigen::Index i = 0; i < n; ++i) final_state[static_cast<std::size_t>(i)] = last[layout.state_col(i)];
    out["final_state"] = final_state;
    out["max_abs_u_v"] = rec.input(0).cwiseAbs().maxCoeff();
    if (run.has_catch) {
        // Balance engaged at the first sample after the last one in swing-up (mode 1).
        const auto mode = rec.mode();
        std::int64_t caught = 0;
        for (std::int64_t k = 0; k < N; ++k)
            if (mode(static_cast<Eigen::Index>(k)) != 1) caught = k + 1;
        out["balance_engaged_s"] = caught < N ? nlohmann::json(t(static_cast<Eigen::Index>(caught))) : nlohmann::json();
    }
    return out;
}

Simulation simulate(const nlohmann::json& req) {
    Simulation sim;
    sim.run = prepare_run(req);
    PreparedRun& run = sim.run;
    sim.recording = std::make_unique<core::Recording>(run.layout, run.samples());
    sim.outcome = core::run_experiment(*run.rig, *run.controller, *sim.recording, run.duration_s, run.dt_s, run.options);
    if (sim.outcome.status() == "failed") {
        const Eigen::VectorXd* x = run.rig->true_state();
        if (x && !x->allFinite())
            throw RequestError("", "the simulation diverged: the state is not finite from t = " +
                                       std::to_string(static_cast<double>(sim.recording->rows()) * run.dt_s) +
                                       " s (an unstable loop, or dt_s too large for the plant)",
                               "diverged");
        throw RequestError("", "the run failed: " + sim.outcome.error, "run");
    }
    sim.result = summarize(run, *sim.recording);
    sim.result["timing"] = timing_json(sim.outcome.timing);
    return sim;
}

nlohmann::json layout_json(const core::SampleLayout& layout) {
    nlohmann::json out = nlohmann::json::array();
    for (const auto& c : layout.columns())
        out.push_back({{"name", c.name}, {"unit", c.unit}, {"role", core::to_string(c.role)}});
    return out;
}

void write_csv(const Simulation& sim, std::ostream& out) { core::write_csv(*sim.recording, out); }

}  // namespace fulcrum::requests
