#include "requests/import_request.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <sstream>

#include "requests/column_mapping.hpp"
#include "requests/csv_reader.hpp"
#include "requests/design.hpp"
#include "requests/json_io.hpp"
#include "requests/metrics_json.hpp"
#include "requests/plant_request.hpp"

namespace fulcrum::requests {

using nlohmann::json;

core::SampleLayout plant_layout(const core::Plant& plant) {
    const auto names = plant.state_names();
    const auto units = plant.state_units();
    std::vector<core::Channel> states, measured, inputs;
    for (std::size_t i = 0; i < names.size(); ++i) states.push_back({names[i], units[i]});
    for (Eigen::Index s : plant.measured_states())
        measured.push_back({names[static_cast<std::size_t>(s)], units[static_cast<std::size_t>(s)]});
    for (Eigen::Index j = 0; j < plant.m(); ++j) inputs.push_back({plant.m() == 1 ? "u" : "u_" + std::to_string(j), "V"});
    return core::SampleLayout(std::move(states), std::move(inputs), std::move(measured));
}

PreparedImport prepare_import(const json& request, std::int64_t max_rows) {
    return as_request_error([&] {
        require_object(request, "body");
        reject_unknown_keys(request, {"plant", "parameter_set", "params", "name", "file", "csv", "columns", "units"}, "");
        PreparedImport out;
        out.plant = plant_from_json(request);
        const core::Plant& plant = *out.plant;
        out.name = string_in(request, "name", "", "name");
        const std::string file = string_in(request, "file", "import.csv", "file");
        if (!request.contains("csv") || !request["csv"].is_string())
            throw RequestError("csv", "csv must be the file's text (a header row, then numeric rows)", "value");
        const ColumnMapping mapping = column_mapping_from_json(request, plant, false);
        // Only measured channels can be stored as measurements.
        const auto measured = plant.measured_states();
        const auto names = plant.state_names();
        for (const auto& [s, col] : mapping.outputs)
            if (std::find(measured.begin(), measured.end(), s) == measured.end()) {
                std::string list;
                for (Eigen::Index m : measured) list += (list.empty() ? "" : ", ") + names[static_cast<std::size_t>(m)];
                throw RequestError("columns.outputs." + names[static_cast<std::size_t>(s)],
                                   names[static_cast<std::size_t>(s)] + " is not a measured channel of " + plant.id() +
                                       " (" + list + "): an imported run stores measurements only",
                                   "value");
            }
        std::istringstream in(request["csv"].get<std::string>());
        CsvTable table;
        try {
            table = read_csv(in, file);
        } catch (const RequestError& e) {
            throw RequestError("csv", e.what(), e.kind());
        }
        const std::int64_t N = static_cast<std::int64_t>(table.rows());
        if (N < 1) throw RequestError("csv", file + " has a header and no data rows", "value");
        if (N > max_rows)
            throw RequestError("csv", file + " has " + std::to_string(N) + " rows; a run keeps at most " + std::to_string(max_rows) +
                                          " (limit max_samples_per_run)", "too_large");
        const MappedRun m = map_columns(plant, table, file, mapping, false);

        out.layout = plant_layout(plant);
        const std::size_t w = out.layout.width();
        out.row_count = N;
        out.rows.assign(static_cast<std::size_t>(N) * w, std::numeric_limits<double>::quiet_NaN());
        const Eigen::Index n = plant.n();
        const double nan = std::numeric_limits<double>::quiet_NaN();
        Eigen::VectorXd u = Eigen::VectorXd::Constant(plant.m(), nan), x_hat = Eigen::VectorXd::Constant(n, nan),
                        y = Eigen::VectorXd::Constant(static_cast<Eigen::Index>(measured.size()), nan);
        for (std::int64_t k = 0; k < N; ++k) {
            const Eigen::Index kk = static_cast<Eigen::Index>(k);
            if (m.u.size()) u(0) = m.u(kk);
            for (std::size_t j = 0; j < m.outputs.size(); ++j) {
                const auto it = std::find(measured.begin(), measured.end(), m.outputs[j]);
                y(it - measured.begin()) = m.y(kk, static_cast<Eigen::Index>(j));
            }
            out.layout.pack(m.t(kk), nullptr, u, x_hat, y, 0, out.rows.data() + static_cast<std::size_t>(k) * w);
        }

        // The spec the store keeps: where the run came from and how it was read, not its text.
        json columns = {{"t", mapping.t}, {"outputs", json::object()}};
        for (std::size_t j = 0; j < mapping.outputs.size(); ++j)
            columns["outputs"][names[static_cast<std::size_t>(mapping.outputs[j].first)]] =
                mapping.outputs[j].second.empty() ? json(nullptr) : json(mapping.outputs[j].second);
        if (m.u.size()) columns["input"] = mapping.input;
        out.spec = {{"source", "imported"}, {"plant", plant.id()}, {"file", file}, {"columns", columns},
                    {"units", mapping.units}, {"rows", N}};
        for (const char* k : {"parameter_set", "params"})
            if (request.contains(k)) out.spec[k] = request[k];

        // Metrics on what was measured, when the balanced signal is.
        std::map<std::string, Eigen::VectorXd> signals;
        for (std::size_t j = 0; j < m.outputs.size(); ++j)
            signals[names[static_cast<std::size_t>(m.outputs[j])]] = m.y.col(static_cast<Eigen::Index>(j));
        if (m.u.size()) signals["u"] = m.u;
        if (signals.count(plant.balanced_signal()) && N >= 2) {
            try {
                out.metrics = run_metrics_json(m.t, signals, plant.balanced_signal());
            } catch (const std::exception& e) {
                out.metrics = {{"error", std::string("no metrics: ") + e.what()}};
            }
        }
        return out;
    });
}

}  // namespace fulcrum::requests
