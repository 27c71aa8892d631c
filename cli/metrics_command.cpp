// `fulcrum metrics --csv FILE --signal NAME [--band 0.05] [--window 10] [--limit-deg NAME=30 ...]`
// The run metrics (requests/metrics_json.hpp) of a recorded run: any CSV with a `t` column in
// seconds (requests/csv.hpp). Prints one JSON object: the metrics block plus "csv", "samples" and
// "columns"; bad arguments or files print {"error", "field", "kind"} and exit 2.
#include "cli/metrics_command.hpp"
#include "cli/args.hpp"
#include "cli/output.hpp"

#include <cmath>
#include <cstdlib>
#include <iostream>
#include <map>
#include <optional>
#include <string>

#include "core/control/errors.hpp"
#include "requests/csv_reader.hpp"
#include "requests/design.hpp"
#include "requests/metrics_json.hpp"

namespace fulcrum::cli {

namespace {

const char* const kMetricsUsage =
    "usage: fulcrum metrics --csv FILE --signal NAME [--band 0.05] [--window 10] [--limit-deg NAME=DEG ...]";

// A finite number > 0, the whole text; else ArgError naming `field`.
double positive_number(const std::string& text, const std::string& flag, const std::string& field) {
    const auto v = parse_finite(text);
    if (!v || !(*v > 0)) throw ArgError{flag + " must be a finite number > 0, got '" + text + "'", field, "value"};
    return *v;
}

struct Args {
    std::string csv, signal;
    double band = 0.05, window_s = 10.0;
    std::map<std::string, double> limits_deg;
    bool help = false;  // --help / -h: the usage, nothing else
};

Args parse_args(int argc, char** argv) {
    Args a;
    std::optional<std::string> csv, signal;
    for (int i = 2; i < argc; ++i) {
        if (is_help_flag(argv[i])) {
            a.help = true;
            return a;
        }
        std::string flag = argv[i], value;
        bool has_value = false;
        if (const auto eq = flag.find('='); flag.rfind("--", 0) == 0 && eq != std::string::npos) {
            value = flag.substr(eq + 1);
            flag = flag.substr(0, eq);
            has_value = true;
        }
        auto take = [&](const std::string& field) {
            if (has_value) return value;
            if (i + 1 >= argc) throw ArgError{flag + " needs a value; " + kMetricsUsage, field, "usage"};
            return std::string(argv[++i]);
        };
        if (flag == "--csv") {
            csv = take("csv");
        } else if (flag == "--signal") {
            signal = take("signal");
        } else if (flag == "--band") {
            a.band = positive_number(take("band"), "--band", "band");
        } else if (flag == "--window") {
            a.window_s = positive_number(take("window"), "--window", "window");
        } else if (flag == "--limit-deg") {
            const std::string spec = take("limit-deg");
            const auto eq = spec.find('=');
            if (eq == std::string::npos || eq == 0)
                throw ArgError{"--limit-deg takes NAME=DEGREES (e.g. pendulum=3), got '" + spec + "'", "limit-deg",
                               "value"};
            a.limits_deg[spec.substr(0, eq)] =
                positive_number(spec.substr(eq + 1), "--limit-deg " + spec.substr(0, eq), "limit-deg");
        } else {
            throw ArgError{"unknown argument '" + std::string(argv[i]) + "'; " + kMetricsUsage, "args", "usage"};
        }
    }
    if (!csv) throw ArgError{std::string("--csv FILE is required; ") + kMetricsUsage, "csv", "missing"};
    if (!signal) throw ArgError{std::string("--signal NAME is required; ") + kMetricsUsage, "signal", "missing"};
    a.csv = *csv;
    a.signal = *signal;
    return a;
}

// The core and the metrics block name their inputs; say them as the user typed them.
std::string cli_field(const std::string& field) {
    if (field == "window_s") return "window";
    if (field == "limits") return "limit-deg";
    return field;
}

// A signal's column: its name, or the name with one of the SI units Fulcrum's CSV header
// writes after it ("theta" -> "theta_rad"), when exactly one is there; -1 otherwise.
int column_index(const requests::CsvTable& table, const std::string& name) {
    const int exact = table.find(name);
    if (exact >= 0) return exact;
    int found = -1;
    for (const char* unit : {"rad", "m", "V", "rad/s", "m/s", "s"}) {
        const int c = table.find(name, unit);
        if (c >= 0 && found >= 0 && c != found) return -1;
        if (c >= 0) found = c;
    }
    return found;
}

}  // namespace

int metrics_command(int argc, char** argv) {
    try {
        const Args args = parse_args(argc, argv);
        if (args.help) return print_usage(kMetricsUsage);
        const requests::CsvTable table = requests::read_csv(args.csv);
        const int ti = table.find("t", "s");
        if (ti < 0)
            throw ArgError{"\"" + args.csv + "\" has no 't' column (time in seconds); columns: " + table.names_list(),
                           "csv", "input"};
        if (table.rows() == 0) throw ArgError{"\"" + args.csv + "\" has a header but no data rows", "csv", "input"};
        if (args.signal == "t")
            throw ArgError{"--signal must name a measured column, not the time 't'; columns: " + table.names_list(),
                           "signal", "value"};
        if (column_index(table, args.signal) < 0)
            throw ArgError{
                "unknown signal '" + args.signal + "': \"" + args.csv + "\" has the columns " + table.names_list(),
                "signal", "value"};
        for (const auto& kv : args.limits_deg)
            if (kv.first == "t" || column_index(table, kv.first) < 0)
                throw ArgError{"--limit-deg names unknown signal '" + kv.first + "'; columns: " + table.names_list(),
                               "limit-deg", "value"};

        const auto& tc = table.columns[static_cast<std::size_t>(ti)];
        const Eigen::VectorXd t = Eigen::Map<const Eigen::VectorXd>(tc.data(), static_cast<Eigen::Index>(tc.size()));
        std::map<std::string, Eigen::VectorXd> signals;
        for (std::size_t j = 0; j < table.names.size(); ++j) {
            if (static_cast<int>(j) == ti) continue;
            const auto& c = table.columns[j];
            signals[table.names[j]] = Eigen::Map<const Eigen::VectorXd>(c.data(), static_cast<Eigen::Index>(c.size()));
        }
        // A signal named bare ("theta") is the column with its unit ("theta_rad", the header
        // Fulcrum's CSV writes): the metrics name the column as the file has it.
        const auto column = [&](const std::string& name) {
            return table.names[static_cast<std::size_t>(column_index(table, name))];
        };
        requests::RunMetricsOptions options;
        options.band = args.band;
        options.window_s = args.window_s;
        for (const auto& kv : args.limits_deg) options.limits_deg[column(kv.first)] = kv.second;

        nlohmann::json out = requests::run_metrics_json(t, signals, column(args.signal), options);
        out["csv"] = args.csv;
        out["samples"] = table.rows();
        out["columns"] = table.names;
        std::cout << readable(out) << "\n";
        return 0;
    } catch (const ArgError& e) {
        return print_error(e.message, e.field, e.kind, 2);
    } catch (const core::Error& e) {
        return print_error(e.what(), cli_field(e.field()), requests::error_kind(e), 2);
    } catch (const std::exception& e) {
        return print_error(std::string("internal error: ") + e.what(), "", "internal", 1);
    }
}

}  // namespace fulcrum::cli
