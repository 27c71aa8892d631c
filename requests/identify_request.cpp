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

// Units a column may be given in, by the unit of what it is read into: factor to SI.
struct UnitTable {
    const char* si;
    std::map<std::string, double> factors;
};
const UnitTable kUnits[] = {
    {"rad", {{"rad", 1.0}, {"deg", 3.14159265358979323846 / 180.0}, {"rev", 2.0 * 3.14159265358979323846}}},
    {"rad/s", {{"rad/s", 1.0}, {"deg/s", 3.14159265358979323846 / 180.0}, {"rpm", 2.0 * 3.14159265358979323846 / 60.0}}},
    {"m", {{"m", 1.0}, {"cm", 0.01}, {"mm", 0.001}}},
    {"m/s", {{"m/s", 1.0}, {"cm/s", 0.01}, {"mm/s", 0.001}}},
    {"s", {{"s", 1.0}, {"ms", 1e-3}, {"us", 1e-6}}},
    {"V", {{"V", 1.0}, {"mV", 1e-3}}},
};

std::string join(const std::vector<std::string>& v) {
    std::string out;
    for (const auto& s : v) out += (out.empty() ? "" : ", ") + s;
    return out;
}

// The factor from the unit the spec gives `column` in to `si`; 1 when none is given.
double unit_factor(const json& units, const std::string& column, const std::string& si) {
    if (!units.contains(column)) return 1.0;
    const std::string field = "units." + column;
    if (!units[column].is_string()) throw RequestError(field, field + " must be a unit name, got " + json_type(units[column]), "value");
    const std::string unit = units[column].get<std::string>();
    for (const UnitTable& t : kUnits) {
        if (si != t.si) continue;
        const auto it = t.factors.find(unit);
        if (it != t.factors.end()) return it->second;
        std::vector<std::string> names;
        for (const auto& f : t.factors) names.push_back(f.first);
        throw RequestError(field, "column \"" + column + "\" is read as " + si + ": its unit must be one of " + join(names) +
                                      ", got \"" + unit + "\"", "value");
    }
    if (unit == si) return 1.0;
    throw RequestError(field, "column \"" + column + "\" is read as " + si + " and cannot be converted from \"" + unit + "\"", "value");
}

struct Columns {
    std::string t = "t", input = "u", excitation;
    std::vector<std::pair<Eigen::Index, std::string>> outputs;  // state, column ("" = default)
};

const std::vector<double>& column_of(const CsvTable& table, const std::string& column, const std::string& field,
                                     const std::string& name) {
    const int c = table.find(column);
    if (c < 0)
        throw RequestError(field, name + " has no column \"" + column + "\"; its columns: " + table.names_list(), "value");
    return table.columns[static_cast<std::size_t>(c)];
}

core::Experiment experiment_from(const core::Plant& plant, const CsvTable& table, const std::string& name,
                                 const std::string& field, const Columns& cols, const json& units, const core::LoopModel& loop) {
    const auto names = plant.state_names();
    const auto state_units = plant.state_units();
    core::Experiment e;
    e.name = name;
    const Eigen::Index N = static_cast<Eigen::Index>(table.rows());
    if (N < 2) throw RequestError(field, name + " has " + std::to_string(N) + " data rows; a fit needs at least 2", "value");
    const auto& t = column_of(table, cols.t, "columns.t", name);
    const double ft = unit_factor(units, cols.t, "s");
    e.t.resize(N);
    for (Eigen::Index k = 0; k < N; ++k) e.t(k) = t[static_cast<std::size_t>(k)] * ft;
    for (Eigen::Index k = 1; k < N; ++k)
        if (!(e.t(k) > e.t(k - 1)))
            throw RequestError("columns.t", name + ": time column \"" + cols.t + "\" is not increasing at data row " +
                                                std::to_string(k + 1) + " (line " + std::to_string(k + 2) + ": " +
                                                core::format_number(t[static_cast<std::size_t>(k)]) + " after " +
                                                core::format_number(t[static_cast<std::size_t>(k - 1)]) + ")",
                               "value");
    if (!loop.closed || table.find(cols.input) >= 0) {
        const auto& u = column_of(table, cols.input, "columns.input", name);
        const double fu = unit_factor(units, cols.input, "V");
        e.u = Eigen::Map<const Eigen::VectorXd>(u.data(), N) * fu;
    }
    if (!cols.excitation.empty()) {
        const auto& x = column_of(table, cols.excitation, "columns.excitation", name);
        e.excitation = Eigen::Map<const Eigen::VectorXd>(x.data(), N) * unit_factor(units, cols.excitation, "V");
    }
    e.y.resize(N, static_cast<Eigen::Index>(cols.outputs.size()));
    for (std::size_t j = 0; j < cols.outputs.size(); ++j) {
        const Eigen::Index s = cols.outputs[j].first;
        const std::string& sname = names[static_cast<std::size_t>(s)];
        std::string column = cols.outputs[j].second;
        if (column.empty()) column = table.find(sname + "_meas") >= 0 ? sname + "_meas" : sname;
        const auto& y = column_of(table, column, "columns.outputs." + sname, name);
        const double f = unit_factor(units, column, state_units[static_cast<std::size_t>(s)]);
        e.y.col(static_cast<Eigen::Index>(j)) = Eigen::Map<const Eigen::VectorXd>(y.data(), N) * f;
        e.outputs.push_back(s);
    }
    return e;
}

json fit_json(const core::Validation& v, const std::string& name) {
    json outputs = json::object();
    for (const auto& f : v.outputs) {
        json o = {{"unit", f.unit}, {"mse", std::isfinite(f.mse) ? json(f.mse) : json(nullptr)}};
        o["fit_percent"] = f.fit_percent.defined() ? json(*f.fit_percent.value) : json(nullptr);
        o["fit_percent_seed003"] = f.fit_percent_seed003.defined() ? json(*f.fit_percent_seed003.value) : json(nullptr);
        if (!f.fit_percent.defined()) o["reason"] = f.fit_percent.reason;
        outputs[f.output] = o;
    }
    json out = {{"data", name}, {"outputs", outputs}, {"diverged", v.diverged}};
    if (v.diverged) out["diverged_at_s"] = v.diverged_at_s;
    return out;
}

}  // namespace

namespace {
CsvTable csv_source(const json& entry, const std::string& field, std::string& name, const std::string& dir) {
    require_object(entry, field, " ({\"csv\": \"run.csv\"})");
    reject_unknown_keys(entry, {"csv", "name"}, field);
    if (!entry.contains("csv") || !entry["csv"].is_string())
        throw RequestError(field + ".csv", field + " needs \"csv\": the path of a CSV file (a stored run's \"run_id\" is read "
                                                   "through the server)", "value");
    const std::string given = entry["csv"].get<std::string>();
    name = string_in(entry, "name", given, field + ".name");
    const std::string path = dir.empty() || given.empty() || given[0] == '/' ? given : dir + "/" + given;
    try {
        return read_csv(path);
    } catch (const RequestError& e) {
        // The reader names the file, the line and the column in its message; the field is
        // the spec's entry that named the file.
        throw RequestError(field + ".csv", e.what(), e.kind());
    }
}
}  // namespace

CsvTable csv_file_source(const json& entry, const std::string& field, std::string& name) {
    return csv_source(entry, field, name, "");
}

DataSource csv_files_in(const std::string& dir) {
    return [dir](const json& entry, const std::string& field, std::string& name) { return csv_source(entry, field, name, dir); };
}

PreparedIdentification prepare_identification(const json& request, const DataSource& source) {
    return as_request_error([&] {
        require_object(request, "spec");
        reject_unknown_keys(request, {"plant", "parameter_set", "params", "data", "validation", "columns", "units", "loop",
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
            throw RequestError("loop", "loop must be \"open\" (the recorded input drives the model) or \"closed\" (the model "
                                       "runs its own loop with the controller's K), got \"" + loop + "\"", "value");
        p.loop.closed = loop == "closed";
        const json controller = object_in(request, "controller", "controller");
        reject_unknown_keys(controller, {"K", "u_limit_v"}, "controller");
        if (p.loop.closed) {
            if (!controller.contains("K"))
                throw RequestError("controller.K", "a closed-loop fit needs the gain the data were recorded with: controller.K "
                                                   "(1 x " + std::to_string(n) + ", u = -K x)", "value");
            p.loop.K = matrix_from_json(controller["K"], "controller.K", false, 64);
            if (p.loop.K.rows() != 1 || p.loop.K.cols() != n)
                throw RequestError("controller.K", "controller.K must be 1 x " + std::to_string(n) + ", got " +
                                                       std::to_string(p.loop.K.rows()) + " x " + std::to_string(p.loop.K.cols()),
                                   "dimension");
            if (!p.loop.K.allFinite()) throw RequestError("controller.K", "controller.K must be finite", "non_finite");
        } else if (controller.contains("K")) {
            throw RequestError("controller.K", "controller.K is for \"loop\": \"closed\"; an open-loop fit uses the recorded input", "value");
        }
        NumberRange positive;
        positive.min = 0;
        positive.min_open = true;
        positive.unit = " V";
        p.loop.u_limit_v = number_in(controller, "u_limit_v", plant.default_saturation_v(), "controller.u_limit_v", positive);

        // ---- columns and units
        const json columns = object_in(request, "columns", "columns");
        reject_unknown_keys(columns, {"t", "outputs", "input", "excitation"}, "columns");
        Columns cols;
        cols.t = string_in(columns, "t", "t", "columns.t");
        cols.input = string_in(columns, "input", "u", "columns.input");
        cols.excitation = string_in(columns, "excitation", "", "columns.excitation");
        if (!cols.excitation.empty() && !p.loop.closed)
            throw RequestError("columns.excitation", "an excitation column is added to the model's own loop: it needs \"loop\": \"closed\"",
                               "value");
        const json outputs = object_in(columns, "outputs", "columns.outputs");
        if (outputs.empty()) {
            for (Eigen::Index s : plant.measured_states()) cols.outputs.push_back({s, ""});
        } else {
            for (const auto& [state, col] : outputs.items()) {
                const std::string field = "columns.outputs." + state;
                const auto it = std::find(names.begin(), names.end(), state);
                if (it == names.end())
                    throw RequestError(field, "\"" + state + "\" is not a state of " + plant.id() + "; its states: " + join(names), "value");
                if (!col.is_string()) throw RequestError(field, field + " must be a column name, got " + json_type(col), "value");
                cols.outputs.push_back({static_cast<Eigen::Index>(it - names.begin()), col.get<std::string>()});
            }
        }
        const json units = object_in(request, "units", "units");

        // ---- the data
        std::vector<std::pair<const core::Experiment*, std::string>> checked;  // each experiment, its field
        const auto read_list = [&](const std::string& key, bool required) {
            std::vector<core::Experiment> out;
            if (!request.contains(key)) {
                if (required) throw RequestError(key, "no " + key + ": give a list of runs ([{\"csv\": \"run.csv\"}])", "value");
                return out;
            }
            const json& list = request[key];
            if (!list.is_array() || (required && list.empty()))
                throw RequestError(key, key + " must be a non-empty list of runs ([{\"csv\": \"run.csv\"}]), got " + json_type(list), "value");
            if (list.size() > 16) throw RequestError(key, key + " lists " + std::to_string(list.size()) + " runs; at most 16", "too_large");
            for (std::size_t i = 0; i < list.size(); ++i) {
                const std::string field = index_field(key, i);
                std::string name;
                const CsvTable table = source(list[i], field, name);
                out.push_back(experiment_from(plant, table, name, field, cols, units, p.loop));
            }
            return out;
        };
        p.data = read_list("data", true);
        p.validation = read_list("validation", false);
        for (std::size_t i = 0; i < p.data.size(); ++i) checked.push_back({&p.data[i], index_field("data", i)});
        for (std::size_t i = 0; i < p.validation.size(); ++i) checked.push_back({&p.validation[i], index_field("validation", i)});

        // ---- what to estimate
        const json estimate = object_in(request, "estimate", "estimate", " ({\"b_r\": {\"initial\": 0.003}})");
        for (const auto& [name, g] : estimate.items()) {
            const std::string field = "estimate." + name;
            require_object(g, field, " ({\"initial\": 0.003, \"min\": 1e-5, \"max\": 0.1})");
            reject_unknown_keys(g, {"initial", "min", "max", "tied"}, field);
            core::ParameterGuess guess;
            guess.name = name;
            if (!g.contains("initial")) throw RequestError(field + ".initial", field + " needs an initial guess", "value");
            guess.initial = number_in(g, "initial", 0.0, field + ".initial");
            guess.min = number_in(g, "min", guess.min, field + ".min");
            guess.max = number_in(g, "max", guess.max, field + ".max");
            if (g.contains("tied")) {
                if (!g["tied"].is_array()) throw RequestError(field + ".tied", field + ".tied must be a list of parameter names", "value");
                for (const auto& t : g["tied"]) {
                    if (!t.is_string()) throw RequestError(field + ".tied", field + ".tied must be a list of parameter names", "value");
                    guess.tied.push_back(t.get<std::string>());
                }
            }
            p.estimate.push_back(guess);
        }

        // ---- start states
        const json x0 = request.contains("x0") ? request["x0"] : json(p.estimate.empty() ? "first_sample" : "estimate");
        if (x0.is_string()) {
            const std::string how = x0.get<std::string>();
            if (how != "estimate" && how != "first_sample")
                throw RequestError("x0", "x0 must be \"estimate\", \"first_sample\" or a state vector, got \"" + how + "\"", "value");
            if (how == "estimate" && p.estimate.empty())
                throw RequestError("x0", "x0 \"estimate\" needs a parameter to estimate; a validation starts from \"first_sample\" "
                                         "or a given state", "value");
            p.estimate_x0 = how == "estimate";
            for (auto* list : {&p.data, &p.validation})
                for (core::Experiment& e : *list) e.x0 = core::start_state_from_data(plant, e, 0);
        } else {
            const Eigen::VectorXd given = vector_from_json(x0, "x0", 64);
            if (given.size() != n)
                throw RequestError("x0", "x0 has " + std::to_string(given.size()) + " entries, " + plant.id() + " has " +
                                             std::to_string(n) + " states (" + join(names) + ")", "dimension");
            for (auto* list : {&p.data, &p.validation})
                for (core::Experiment& e : *list) e.x0 = given;
        }
        p.options.estimate_x0 = p.estimate_x0;

        // ---- options
        const json options = object_in(request, "options", "options");
        reject_unknown_keys(options, {"segment_s", "max_step_s", "max_iterations", "output_weights"}, "options");
        NumberRange seg;
        seg.min = 0;
        seg.unit = " s";
        p.options.segment_s = number_in(options, "segment_s", 0.0, "options.segment_s", seg);
        NumberRange step;
        step.min = 1e-6;
        step.max = 0.1;
        step.unit = " s";
        p.options.simulation.max_step_s = number_in(options, "max_step_s", 1e-3, "options.max_step_s", step);
        NumberRange iters;
        iters.min = 1;
        iters.max = 1000;
        iters.whole = true;
        p.options.max_iterations = static_cast<int>(number_in(options, "max_iterations", 100, "options.max_iterations", iters));
        const json weights = object_in(options, "output_weights", "options.output_weights");
        if (!weights.empty()) {
            p.options.state_weights = Eigen::VectorXd::Ones(n);
            NumberRange w;
            w.min = 0;
            w.min_open = true;
            for (const auto& [state, v] : weights.items()) {
                const std::string field = "options.output_weights." + state;
                const auto it = std::find(names.begin(), names.end(), state);
                if (it == names.end()) throw RequestError(field, "\"" + state + "\" is not a state of " + plant.id(), "value");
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
        }
        return p;
    });
}

namespace {
json identify_report(PreparedIdentification& p, const std::function<bool(const core::GreyBoxIteration&)>& on_iteration) {
    json out = {{"plant", p.plant->id()}, {"loop", p.loop.closed ? "closed" : "open"}};
    std::unique_ptr<core::Plant> model = p.plant->clone();
    std::vector<Eigen::VectorXd> starts;
    for (const auto& e : p.data) starts.push_back(e.x0);
    json parameters = json::object();
    if (!p.estimate.empty()) {
        core::GreyBoxOptions o = p.options;
        o.on_iteration = on_iteration;
        const core::GreyBoxResult r = core::estimate_grey_box(*p.plant, p.data, p.loop, p.estimate, o);
        if (!r.identifiable && !r.cancelled)
            throw RequestError("estimate", "the data cannot identify this parameter set: " + r.not_identifiable,
                               "not_identifiable");
        json names = json::array();
        for (const auto& e : r.parameters) {
            json j = {{"value", e.value}, {"initial", e.initial}, {"unit", e.unit}, {"log", e.log},
                      {"at_bound", e.at_bound.empty() ? json(nullptr) : json(e.at_bound)}};
            j["std_error"] = e.std_error ? json(*e.std_error) : json(nullptr);
            j["relative_std_error"] = e.std_error && e.value != 0 ? json(*e.std_error / std::abs(e.value)) : json(nullptr);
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
        starts = r.x0;
    } else {
        out["warnings"] = json::array();
    }
    out["parameters"] = parameters;
    json x0s = json::array();
    for (const auto& x : starts) x0s.push_back(std::vector<double>(x.data(), x.data() + x.size()));
    out["x0"] = x0s;
    // The fits: the estimation data from their (estimated) starts, the validation data from theirs.
    json est = json::array(), val = json::array();
    for (std::size_t i = 0; i < p.data.size(); ++i) {
        core::Experiment e = p.data[i];
        e.x0 = starts[i];
        est.push_back(fit_json(core::validate_model(*model, e, p.loop, p.options.simulation), e.name));
    }
    for (const auto& e : p.validation) val.push_back(fit_json(core::validate_model(*model, e, p.loop, p.options.simulation), e.name));
    out["fit"] = {{"estimation", est}, {"validation", val}, {"normalization", "fit_percent = 100 (1 - ||y - y_hat|| / ||y - mean(y)||) "
                                                                              "(MATLAB's compare); fit_percent_seed003 divides the RMS error "
                                                                              "by |mean(y)| (seed 003 eq. 21)"}};
    json params = json::object();
    for (const auto& q : model->parameters()) params[q.name] = q.value;
    out["params"] = params;
    return out;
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
