#include "requests/identify_request.hpp"

#include <cmath>
#include <map>

#include "core/control/checks.hpp"
#include "core/identify/validation.hpp"
#include "requests/design.hpp"
#include "requests/json_io.hpp"
#include "requests/plant_request.hpp"

namespace fulcrum::requests {

namespace {

using nlohmann::json;

core::Experiment experiment_from(const core::Plant& plant, const DataTable& data, const std::string& field,
                                 const ColumnMapping& top, const core::LoopModel& loop) {
    const Eigen::Index N = static_cast<Eigen::Index>(data.table.rows());
    if (N < 2)
        throw RequestError(field, data.name + " has " + std::to_string(N) + " data rows; a fit needs at least 2",
                           "value");
    // A stored run has the store's own names in SI units (t, <state>_meas, u): the spec's
    // mapping is for files.
    ColumnMapping mapping = data.stored ? column_mapping_from_json(json::object(), plant, false) : top;
    // A stored run's excitation (regenerated from its spec by the server) joins its loop.
    if (data.stored && loop.closed && data.table.find("excitation") >= 0) mapping.excitation = "excitation";
    MappedRun m = map_columns(plant, data.table, data.name, mapping, !loop.closed);
    core::Experiment e;
    e.name = data.name;
    e.t = std::move(m.t);
    e.u = std::move(m.u);
    e.excitation = std::move(m.excitation);
    e.outputs = std::move(m.outputs);
    e.y = std::move(m.y);
    e.held = std::move(m.held);  // a "held" column: those rows are not fitted
    return e;
}

// The overlay's series, at most kSeriesPoints a series (every k-th sample): enough for a
// plot, a bounded answer whatever the run's length.
constexpr Eigen::Index kSeriesPoints = 1000;

json fit_json(const core::Validation& v, const core::Experiment& e) {
    json outputs = json::object();
    const Eigen::Index N = e.t.size();
    const Eigen::Index step = std::max<Eigen::Index>(1, (N + kSeriesPoints - 1) / kSeriesPoints);
    std::vector<double> t;
    for (Eigen::Index k = 0; k < N; k += step) t.push_back(e.t(k));
    json series = {{"t", t}};
    for (std::size_t j = 0; j < v.outputs.size(); ++j) {
        const auto& f = v.outputs[j];
        json o = {{"unit", f.unit}, {"mse", std::isfinite(f.mse) ? json(f.mse) : json(nullptr)}};
        o["fit_percent"] = f.fit_percent.defined() ? json(*f.fit_percent.value) : json(nullptr);
        o["fit_percent_seed003"] = f.fit_percent_seed003.defined() ? json(*f.fit_percent_seed003.value) : json(nullptr);
        if (!f.fit_percent.defined()) o["reason"] = f.fit_percent.reason;
        outputs[f.output] = o;
        json measured = json::array(), simulated = json::array();
        const Eigen::Index c = static_cast<Eigen::Index>(j);
        for (Eigen::Index k = 0; k < N; k += step) {
            measured.push_back(std::isfinite(v.measured(k, c)) ? json(v.measured(k, c)) : json(nullptr));
            simulated.push_back(std::isfinite(v.simulated(k, c)) ? json(v.simulated(k, c)) : json(nullptr));
        }
        series[f.output] = {{"measured", measured}, {"simulated", simulated}};
    }
    json out = {{"data", e.name}, {"outputs", outputs}, {"diverged", v.diverged}, {"series", series}};
    // Rows marked held (not measured) are left out of the fit figures: how many.
    if (!e.held.empty()) out["held_rows"] = e.t.size() - e.measured_rows();
    if (v.diverged) out["diverged_at_s"] = v.diverged_at_s;
    return out;
}

}  // namespace

namespace {
DataTable csv_source(const json& entry, const std::string& field, const std::string& dir) {
    require_object(entry, field, " ({\"csv\": \"run.csv\"})");
    reject_unknown_keys(entry, {"csv", "name"}, field);
    if (!entry.contains("csv") || !entry["csv"].is_string())
        throw RequestError(field + ".csv",
                           field +
                               " needs \"csv\": the path of a CSV file (a stored run's \"run_id\" is read "
                               "through the server)",
                           "value");
    const std::string given = entry["csv"].get<std::string>();
    DataTable d;
    d.name = string_in(entry, "name", given, field + ".name");
    const std::string path = dir.empty() || given.empty() || given[0] == '/' ? given : dir + "/" + given;
    try {
        d.table = read_csv(path);
        return d;
    } catch (const RequestError& e) {
        // The reader names the file, the line and the column in its message; the field is
        // the spec's entry that named the file.
        throw RequestError(field + ".csv", e.what(), e.kind());
    }
}
}  // namespace

DataTable csv_file_source(const json& entry, const std::string& field) { return csv_source(entry, field, ""); }

DataSource csv_files_in(const std::string& dir) {
    return [dir](const json& entry, const std::string& field) { return csv_source(entry, field, dir); };
}

PreparedIdentification prepare_identification(const json& request, const DataSource& source,
                                              std::int64_t max_substeps_per_sample) {
    return as_request_error([&] {
        require_object(request, "spec");
        reject_unknown_keys(request,
                            {"plant", "parameter_set", "params", "data", "validation", "columns", "units", "loop",
                             "controller", "x0", "estimate", "options", "name", "description"},
                            "");
        PreparedIdentification p;
        p.plant = plant_from_json(request);
        const core::Plant& plant = *p.plant;
        const Eigen::Index n = plant.n();
        const auto names = plant.state_names();

        // ---- the loop
        const std::string loop = string_in(request, "loop", "open", "loop");
        if (loop != "open" && loop != "closed")
            throw RequestError("loop",
                               "loop must be \"open\" (the recorded input drives the model) or \"closed\" (the model "
                               "runs its own loop with the controller's K), got \"" +
                                   loop + "\"",
                               "value");
        p.loop.closed = loop == "closed";
        const json controller = object_in(request, "controller", "controller");
        reject_unknown_keys(controller, {"K", "u_limit_v"}, "controller");
        if (!p.loop.closed && controller.contains("K"))
            throw RequestError("controller.K",
                               "controller.K is for \"loop\": \"closed\"; an open-loop fit uses the recorded input",
                               "value");
        NumberRange positive;
        positive.min = 0;
        positive.min_open = true;
        positive.unit = " V";
        p.loop.u_limit_v =
            number_in(controller, "u_limit_v", plant.default_saturation_v(), "controller.u_limit_v", positive);

        // ---- columns and units (of CSV files; a stored run's are its own)
        const ColumnMapping cols = column_mapping_from_json(request, plant, true);
        if (!cols.excitation.empty() && !p.loop.closed)
            throw RequestError("columns.excitation",
                               "an excitation column is added to the model's own loop: it needs \"loop\": \"closed\"",
                               "value");

        // ---- the data
        std::vector<std::pair<const core::Experiment*, std::string>> checked;  // each experiment, its field
        json recorded_K;                                                       // the first stored estimation run's gain
        const auto read_list = [&](const std::string& key, bool required) {
            std::vector<core::Experiment> out;
            if (!request.contains(key)) {
                if (required)
                    throw RequestError(key, "no " + key + ": give a list of runs ([{\"csv\": \"run.csv\"}])", "value");
                return out;
            }
            const json& list = request[key];
            if (!list.is_array() || (required && list.empty()))
                throw RequestError(
                    key, key + " must be a non-empty list of runs ([{\"csv\": \"run.csv\"}]), got " + json_type(list),
                    "value");
            if (list.size() > 16)
                throw RequestError(key, key + " lists " + std::to_string(list.size()) + " runs; at most 16",
                                   "too_large");
            for (std::size_t i = 0; i < list.size(); ++i) {
                const std::string field = index_field(key, i);
                DataTable data = source(list[i], field);
                if (data.run_id >= 0) (key == "data" ? p.estimation_runs : p.validation_runs).push_back(data.run_id);
                if (key == "data" && !data.K.is_null() && recorded_K.is_null()) recorded_K = data.K;
                out.push_back(experiment_from(plant, data, field, cols, p.loop));
            }
            return out;
        };
        p.data = read_list("data", true);
        p.validation = read_list("validation", false);
        for (std::size_t i = 0; i < p.data.size(); ++i) checked.push_back({&p.data[i], index_field("data", i)});
        for (std::size_t i = 0; i < p.validation.size(); ++i)
            checked.push_back({&p.validation[i], index_field("validation", i)});

        // ---- the gain of a closed loop: the spec's, else the stored run's own
        if (p.loop.closed) {
            std::string kfield = "controller.K";
            json K;
            if (controller.contains("K")) {
                K = controller["K"];
            } else if (!recorded_K.is_null()) {
                K = recorded_K;
                kfield = "data[0]";
            } else {
                throw RequestError("controller.K",
                                   "a closed-loop fit needs the gain the data were recorded with: controller.K "
                                   "(1 x " +
                                       std::to_string(n) + ", u = -K x), or a stored run's (\"run_id\")",
                                   "value");
            }
            p.loop.K = matrix_from_json(K, kfield, false, 64);
            if (p.loop.K.rows() != 1 || p.loop.K.cols() != n)
                throw RequestError(kfield,
                                   kfield + (kfield == "controller.K" ? "" : "'s gain") + " must be 1 x " +
                                       std::to_string(n) + ", got " + std::to_string(p.loop.K.rows()) + " x " +
                                       std::to_string(p.loop.K.cols()),
                                   "dimension");
            if (!p.loop.K.allFinite()) throw RequestError(kfield, kfield + " must be finite", "non_finite");
        }

        // ---- what to estimate
        const json estimate = object_in(request, "estimate", "estimate", " ({\"b_r\": {\"initial\": 0.003}})");
        for (const auto& [name, g] : estimate.items()) {
            const std::string field = "estimate." + name;
            require_object(g, field, " ({\"initial\": 0.003, \"min\": 1e-5, \"max\": 0.1})");
            reject_unknown_keys(g, {"initial", "min", "max", "tied"}, field);
            core::ParameterGuess guess;
            guess.name = name;
            if (!g.contains("initial"))
                throw RequestError(field + ".initial", field + " needs an initial guess", "value");
            guess.initial = number_in(g, "initial", 0.0, field + ".initial");
            guess.min = number_in(g, "min", guess.min, field + ".min");
            guess.max = number_in(g, "max", guess.max, field + ".max");
            if (g.contains("tied")) {
                if (!g["tied"].is_array())
                    throw RequestError(field + ".tied", field + ".tied must be a list of parameter names", "value");
                for (const auto& t : g["tied"]) {
                    if (!t.is_string())
                        throw RequestError(field + ".tied", field + ".tied must be a list of parameter names", "value");
                    guess.tied.push_back(t.get<std::string>());
                }
            }
            p.estimate.push_back(guess);
        }

        // Names, bounds and the model's support now, not when the fit starts.
        if (!p.estimate.empty() && !plant.sensitivity_unsupported().empty())
            throw RequestError("plant",
                               "cannot estimate " + plant.id() + " parameters: " + plant.sensitivity_unsupported() +
                                   "; a validation (\"estimate\": {}) works",
                               "value");
        core::check_guesses(plant, p.estimate);

        // ---- start states
        // "estimate" (the default, as MATLAB's compare): fitted with the parameters, or alone
        // (core::estimate_start_state) when nothing else is estimated; the data's own first
        // sample is where the search starts.
        const json x0 = request.contains("x0") ? request["x0"] : json("estimate");
        bool x0_given = false;
        if (x0.is_string()) {
            const std::string how = x0.get<std::string>();
            if (how != "estimate" && how != "first_sample")
                throw RequestError(
                    "x0", "x0 must be \"estimate\", \"first_sample\" or a state vector, got \"" + how + "\"", "value");
            p.estimate_x0 = how == "estimate";
            for (auto* list : {&p.data, &p.validation})
                for (core::Experiment& e : *list) e.x0 = core::start_state_from_data(plant, e, 0);
        } else {
            const Eigen::VectorXd given = vector_from_json(x0, "x0", 64);
            if (given.size() != n)
                throw RequestError("x0",
                                   "x0 has " + std::to_string(given.size()) + " entries, " + plant.id() + " has " +
                                       std::to_string(n) + " states (" + join(names) + ")",
                                   "dimension");
            for (auto* list : {&p.data, &p.validation})
                for (core::Experiment& e : *list) e.x0 = given;
            x0_given = true;
        }
        p.options.estimate_x0 = p.estimate_x0;

        // ---- options
        const json options = object_in(request, "options", "options");
        reject_unknown_keys(options, {"segment_s", "max_step_s", "max_iterations", "output_weights", "validation_x0"},
                            "options");
        // The validation runs' start: fitted to their own outputs with the estimated model
        // (default), their first sample, or the given x0.
        const std::string vx0 =
            string_in(options, "validation_x0", x0_given ? "given" : "estimate", "options.validation_x0");
        if (vx0 != "estimate" && vx0 != "first_sample" && !(vx0 == "given" && x0_given))
            throw RequestError(
                "options.validation_x0",
                "options.validation_x0 must be \"estimate\" or \"first_sample\", got \"" + vx0.substr(0, 40) + "\"",
                "value");
        p.estimate_validation_x0 = vx0 == "estimate";
        if (vx0 == "first_sample")
            for (core::Experiment& e : p.validation) e.x0 = core::start_state_from_data(plant, e, 0);
        NumberRange seg;
        seg.min = 0;
        seg.unit = " s";
        p.options.segment_s = number_in(options, "segment_s", 0.0, "options.segment_s", seg);
        NumberRange step;
        step.min = 1e-6;
        step.max = 0.1;
        step.unit = " s";
        p.options.simulation.max_step_s = number_in(options, "max_step_s", 1e-3, "options.max_step_s", step);
        p.options.simulation.max_substeps = max_substeps_per_sample;
        NumberRange iters;
        iters.min = 1;
        iters.max = 1000;
        iters.whole = true;
        p.options.max_iterations =
            static_cast<int>(number_in(options, "max_iterations", 100, "options.max_iterations", iters));
        const json weights = object_in(options, "output_weights", "options.output_weights");
        if (!weights.empty()) {
            p.options.state_weights = Eigen::VectorXd::Ones(n);
            NumberRange w;
            w.min = 0;
            w.min_open = true;
            for (const auto& [state, v] : weights.items()) {
                const std::string field = "options.output_weights." + state;
                const auto it = std::find(names.begin(), names.end(), state);
                if (it == names.end())
                    throw RequestError(field, "\"" + state + "\" is not a state of " + plant.id(), "value");
                p.options.state_weights(it - names.begin()) = number_in(weights, state, 1.0, field, w);
            }
        }
        // The experiments' own checks (time order, finiteness, sizes), before any fit; their
        // errors name the data entry, not the core's own field.
        for (const auto& [e, field] : checked) {
            try {
                core::check_experiment(*e, n, p.loop);
            } catch (const core::Error& err) {
                throw RequestError(field, err.what(), error_kind(err));
            }
            // A gap in t the model would integrate for hours: refused before anything runs.
            try {
                core::check_substeps(*e, p.options.simulation);
            } catch (const core::Error& err) {
                throw RequestError(field, field + ": " + err.what(), "too_large");
            }
        }
        return p;
    });
}

namespace {
void add_fits(const PreparedIdentification& p, const core::Plant& model, const std::vector<Eigen::VectorXd>& starts,
              json& out);

json identify_report(PreparedIdentification& p,
                     const std::function<bool(const core::GreyBoxIteration&)>& on_iteration) {
    bool cancelled = false;
    json out = {{"plant", p.plant->id()}, {"loop", p.loop.closed ? "closed" : "open"}};
    std::unique_ptr<core::Plant> model = p.plant->clone();
    std::vector<Eigen::VectorXd> starts;
    for (const auto& e : p.data) starts.push_back(e.x0);
    json parameters = json::object();
    if (!p.estimate.empty()) {
        core::GreyBoxOptions o = p.options;
        o.on_iteration = on_iteration;
        const core::GreyBoxResult r = core::estimate_grey_box(*p.plant, p.data, p.loop, p.estimate, o);
        cancelled = r.cancelled;
        if (!r.identifiable && !r.cancelled)
            throw RequestError("estimate", "the data cannot identify this parameter set: " + r.not_identifiable,
                               "not_identifiable");
        json names = json::array();
        for (const auto& e : r.parameters) {
            json j = {{"value", e.value},
                      {"initial", e.initial},
                      {"unit", e.unit},
                      {"log", e.log},
                      {"at_bound", e.at_bound.empty() ? json(nullptr) : json(e.at_bound)}};
            j["std_error"] = e.std_error ? json(*e.std_error) : json(nullptr);
            j["relative_std_error"] =
                e.std_error && e.value != 0 ? json(*e.std_error / std::abs(e.value)) : json(nullptr);
            if (std::isfinite(e.min)) j["min"] = e.min;
            if (std::isfinite(e.max)) j["max"] = e.max;
            if (!e.tied.empty()) j["tied"] = e.tied;
            parameters[e.name] = j;
            names.push_back(e.name);
            model->set_parameter(e.name, e.value);
            for (const auto& t : e.tied) model->set_parameter(t, e.value);
        }
        json corr = json::array();
        for (Eigen::Index i = 0; i < r.correlation.rows(); ++i) {
            json row = json::array();
            for (Eigen::Index j = 0; j < r.correlation.cols(); ++j)
                row.push_back(std::isfinite(r.correlation(i, j)) ? json(r.correlation(i, j)) : json(nullptr));
            corr.push_back(row);
        }
        out["correlation"] = {{"names", names}, {"matrix", corr}};
        out["iterations"] = r.iterations;
        out["cost"] = r.cost;
        out["converged"] = r.converged;
        out["cancelled"] = r.cancelled;
        out["termination"] = r.termination;
        out["identifiable"] = r.identifiable;
        out["warnings"] = r.warnings;
        out["sigma"] = r.sigma;
        out["ssr"] = r.ssr;
        out["residuals"] = r.residuals;
        out["unknowns"] = r.unknowns;
        out["reciprocal_condition"] = r.reciprocal_condition;
        if (r.x0.size() == starts.size()) starts = r.x0;
    } else {
        out["warnings"] = json::array();
        // A validation with "x0": "estimate": each run's start fitted alone.
        if (p.estimate_x0 && !cancelled) {
            try {
                for (std::size_t i = 0; i < p.data.size(); ++i)
                    starts[i] = core::estimate_start_state(*model, p.data[i], p.loop, p.options.simulation).x0;
            } catch (const core::SimulationCancelled&) {
                cancelled = true;
            }
        }
    }
    out["parameters"] = parameters;
    json x0s = json::array();
    for (const auto& x : starts) x0s.push_back(std::vector<double>(x.data(), x.data() + x.size()));
    out["x0"] = x0s;
    json params = json::object();
    for (const auto& q : model->parameters()) params[q.name] = q.value;
    out["params"] = params;
    // Cancelled: the work ends here, the fits are not computed (each is a model simulation).
    if (!cancelled) {
        try {
            add_fits(p, *model, starts, out);
            return out;
        } catch (const core::SimulationCancelled&) {
            cancelled = true;
        }
    }
    out["cancelled"] = true;
    out["warnings"].push_back("cancelled: the model's fits to the data were not computed");
    return out;
}

// The fits: the estimation data from their (estimated) starts, the validation data from theirs.
void add_fits(const PreparedIdentification& p, const core::Plant& model, const std::vector<Eigen::VectorXd>& starts,
              json& out) {
    json est = json::array(), val = json::array();
    for (std::size_t i = 0; i < p.data.size(); ++i) {
        core::Experiment e = p.data[i];
        e.x0 = starts[i];
        est.push_back(fit_json(core::validate_model(model, e, p.loop, p.options.simulation), e));
    }
    json vx0s = json::array();
    for (core::Experiment e : p.validation) {
        if (p.estimate_validation_x0) e.x0 = core::estimate_start_state(model, e, p.loop, p.options.simulation).x0;
        vx0s.push_back(std::vector<double>(e.x0.data(), e.x0.data() + e.x0.size()));
        val.push_back(fit_json(core::validate_model(model, e, p.loop, p.options.simulation), e));
    }
    out["validation_x0"] = vx0s;
    out["fit"] = {{"estimation", est},
                  {"validation", val},
                  {"normalization",
                   "fit_percent = 100 (1 - ||y - y_hat|| / ||y - mean(y)||) "
                   "(MATLAB's compare); fit_percent_seed003 divides the RMS error "
                   "by |mean(y)| (seed 003 eq. 21)"}};
}

// The core names its options bare ("segment_s"); the spec has them under "options".
[[noreturn]] void rethrow_with_spec_field(const core::Error& e) {
    std::string field = e.field();
    if (field == "segment_s" || field == "output_weights" || field == "max_step_s") field = "options." + field;
    throw RequestError(field, e.what(), error_kind(e));
}

}  // namespace

json identify(PreparedIdentification& p, const std::function<bool(const core::GreyBoxIteration&)>& on_iteration) {
    return as_request_error([&] {
        try {
            return identify_report(p, on_iteration);
        } catch (const core::Error& e) {
            rethrow_with_spec_field(e);
        }
    });
}

}  // namespace fulcrum::requests
