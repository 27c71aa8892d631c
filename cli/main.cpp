// fulcrum: the command-line face of the lab console. Every subcommand reads a JSON spec
// (a file, or "-" for stdin) and prints one JSON object on stdout:
//   exit 0  the result
//   exit 2  {"error": "...", "field": "...", "kind": "..."}: the input is wrong, the
//           message says which field and why
//   exit 1  {"error": "...", "field": ""}: a fault of Fulcrum's own (please report it)
#include <sys/stat.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <functional>
#include <iostream>
#include <sstream>
#include <string>

#include "cli/metrics_command.hpp"
#include "cli/output.hpp"
#include "cli/serve_command.hpp"
#include "cli/virtual_device_command.hpp"
#include "core/log/logger.hpp"
#include "core/runtime/csv_writer.hpp"
#include "requests/design.hpp"
#include "requests/identify_request.hpp"
#include "requests/json_parse.hpp"
#include "requests/run_request.hpp"

namespace {

using fulcrum::cli::is_help_flag;
using fulcrum::cli::print_error;
using fulcrum::cli::print_usage;
using fulcrum::cli::readable;

constexpr const char* kVersion = "0.1.0";

const char* const kUsage = R"(usage: fulcrum <command> [args]

commands:
  design SPEC.json   state-feedback design (lqr, dlqr, lqrd, place) -> K, poles
  simulate SPEC.json [--csv OUT.csv]
                     run an experiment on a simulated rig, print its metrics
  c2d SPEC.json      discretize a continuous model (zoh, foh, tustin)
  identify SPEC.json [--progress]
                     grey-box estimation of plant parameters from recorded runs (CSV), or
                     the validation of a model against them (MSE, FitPercent); --progress
                     prints each iteration's cost on stderr
  metrics --csv FILE --signal NAME [--band 0.05] [--window 10]
                     balance time, deviation index and spreads of a recorded run
  serve [--host H] [--port 8080] [--db FILE] [--web DIR] [--token T]  the lab server
  virtual-device --plant furuta [--x0 ARM,PEND,ARM_DOT,PEND_DOT | --x0-deg ...]
                 [--zero-counts ARM,PEND] [--fault SPEC]... [--seed N] [--duration S]
                 [--stats-file FILE]
                     the Arduino pendulum's firmware on a pseudo-terminal (rad, rad/s;
                     --x0-deg: deg, deg/s): prints its path (/dev/pts/N) first, runs until
                     SIGINT/SIGTERM or --duration, then prints its statistics as a JSON line.
                     Faults: drop:P corrupt:P garbage:P stall:T0:DURATION unplug:T
  version            print the version
  help               this text

Every command takes --log-level error|warn|info|debug|off (diagnostics on stderr; default
warn, for serve info). SPEC.json may be "-" to read the spec from standard input. See docs/cli.md.
)";

// The usage of each command main() runs itself, for its --help (and its usage errors).
const char* const kSimulateUsage = "usage: fulcrum simulate SPEC.json [--csv OUT.csv]";
const char* const kIdentifyUsage = "usage: fulcrum identify SPEC.json [--progress]";
const char* const kVersionUsage = "usage: fulcrum version";

std::string spec_usage(const std::string& command) {
    return "usage: fulcrum " + command + " SPEC.json (or - for stdin)";
}

struct InputError {
    std::string message, field;
};

// The largest spec read (16 MiB; the server takes 1 MiB bodies): a file that is no spec
// (/dev/zero, a log) is refused after that much, not read whole into memory.
constexpr std::size_t kMaxSpecBytes = std::size_t{16} << 20;

// At most kMaxSpecBytes of `in`; InputError past that.
std::string read_capped(std::istream& in, const std::string& path) {
    std::string text;
    char chunk[65536];
    while (in.read(chunk, sizeof chunk) || in.gcount() > 0) {
        text.append(chunk, static_cast<std::size_t>(in.gcount()));
        if (text.size() > kMaxSpecBytes)
            throw InputError{"spec \"" + path + "\" is larger than " + std::to_string(kMaxSpecBytes >> 20) +
                                 " MiB; is it a spec file?",
                             "SPEC"};
    }
    return text;
}

std::string read_spec(const std::string& path) {
    if (path == "-") return read_capped(std::cin, "-");
    // A pipe (<(...), /dev/stdin) is fine; a folder is not a spec.
    struct stat st {};
    if (::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode))
        throw InputError{"spec file \"" + path + "\" is a directory", "SPEC"};
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError{"cannot open spec file \"" + path + "\": " + std::strerror(errno), "SPEC"};
    return read_capped(in, path);
}

nlohmann::json parse_spec(const std::string& text, const std::string& path) {
    try {
        // The nesting limit first: a spec nested 100,000 deep is refused, not a stack overflow.
        return fulcrum::requests::parse_request_json(text);
    } catch (const fulcrum::requests::RequestError& e) {
        throw InputError{"spec \"" + path + "\": " + e.what(), "SPEC"};
    } catch (const nlohmann::json::out_of_range& e) {
        // 1e999 and the like: the parser refuses numbers that overflow a double.
        throw InputError{
            "spec \"" + path + "\" has a number that is not finite (" + e.what() + "); every number must be finite",
            "SPEC"};
    } catch (const nlohmann::json::exception& e) {
        throw InputError{"spec \"" + path + "\" is not valid JSON: " + e.what() +
                             " (JSON has no NaN or Infinity: every number must be finite)",
                         "SPEC"};
    }
}

// Runs a command body and turns its exceptions into the CLI's answers: exit 2 for bad
// input (the file, the JSON, a field), exit 1 for a fault of Fulcrum's own.
template <class F>
int guarded(F&& body) {
    try {
        return body();
    } catch (const InputError& e) {
        return print_error(e.message, e.field, "input", 2);
    } catch (const fulcrum::core::Error& e) {
        return print_error(e.what(), e.field(), fulcrum::requests::error_kind(e), 2);
    } catch (const std::exception& e) {
        return print_error(std::string("internal error: ") + e.what(), "", "internal", 1);
    }
}

// fulcrum simulate SPEC.json [--csv OUT.csv]
int simulate_command(int argc, char** argv) {
    std::string spec_path, csv_path;
    for (int i = 2; i < argc; ++i) {
        const std::string a = argv[i];
        if (is_help_flag(a)) return print_usage(kSimulateUsage);
        if (a == "--csv" && i + 1 < argc) csv_path = argv[++i];
        else if (spec_path.empty()) spec_path = a;
        else return print_error(kSimulateUsage, "SPEC", "usage", 2);
    }
    if (spec_path.empty()) return print_error(kSimulateUsage, "SPEC", "usage", 2);
    return guarded([&] {
        const nlohmann::json spec = parse_spec(read_spec(spec_path), spec_path);
        std::ofstream csv;
        if (!csv_path.empty()) {
            // Opened before the run, so a bad path fails fast, not after a long simulation.
            csv.open(csv_path, std::ios::binary | std::ios::trunc);
            if (!csv) throw InputError{"cannot write CSV file \"" + csv_path + "\": " + std::strerror(errno), "--csv"};
        }
        const auto sim = fulcrum::requests::simulate(spec);
        nlohmann::json out = sim.result;
        if (!csv_path.empty()) {
            fulcrum::requests::write_csv(sim, csv);
            csv.close();
            if (!csv) throw InputError{"writing CSV file \"" + csv_path + "\" failed", "--csv"};
            // The columns as the file's header names them (each with its unit).
            nlohmann::json columns = nlohmann::json::array();
            for (const auto& c : sim.run.layout.columns())
                columns.push_back(fulcrum::core::csv_column_name(c.name, c.unit));
            out["csv"] = {{"path", csv_path}, {"columns", columns}, {"rows", sim.recording->rows()}};
        }
        std::cout << readable(out) << "\n";
        return 0;
    });
}

// fulcrum identify SPEC.json [--progress]
int identify_command(int argc, char** argv) {
    std::string spec_path;
    bool progress = false;
    const char* usage = kIdentifyUsage;
    for (int i = 2; i < argc; ++i) {
        const std::string a = argv[i];
        if (is_help_flag(a)) return print_usage(usage);
        if (a == "--progress") progress = true;
        else if (spec_path.empty()) spec_path = a;
        else return print_error(usage, "SPEC", "usage", 2);
    }
    if (spec_path.empty()) return print_error(usage, "SPEC", "usage", 2);
    return guarded([&] {
        const nlohmann::json spec = parse_spec(read_spec(spec_path), spec_path);
        // Relative CSV paths are the spec file's neighbours.
        const std::size_t slash = spec_path.find_last_of('/');
        const std::string dir =
            slash == std::string::npos ? std::string(".") : spec_path.substr(0, slash == 0 ? 1 : slash);
        auto prepared = fulcrum::requests::prepare_identification(spec, fulcrum::requests::csv_files_in(dir));
        std::function<bool(const fulcrum::core::GreyBoxIteration&)> report;
        if (progress)
            report = [](const fulcrum::core::GreyBoxIteration& it) {
                std::cerr << nlohmann::json{{"iteration", it.iteration},
                                            {"cost", it.cost},
                                            {"gradient_norm", it.gradient_norm}}
                                 .dump()
                          << "\n";
                return true;
            };
        std::cout << readable(fulcrum::requests::identify(prepared, report)) << "\n";
        return 0;
    });
}

template <class F>
int run_spec_command(int argc, char** argv, F command) {
    if (argc == 3 && is_help_flag(argv[2])) return print_usage(spec_usage(argv[1]));
    if (argc != 3) return print_error(spec_usage(argv[1]), "SPEC", "usage", 2);
    return guarded([&] {
        const nlohmann::json spec = parse_spec(read_spec(argv[2]), argv[2]);
        std::cout << readable(command(spec)) << "\n";
        return 0;
    });
}

// Takes "--log-level LEVEL" (anywhere after the command) out of argv for the commands other
// than serve, which reads its own (default info): 0, or the exit code of the CLI error.
int take_log_level(int& argc, char** argv) {
    fulcrum::log::set_level(fulcrum::log::Level::warn);
    for (int i = 2; i < argc; ++i) {
        if (std::string(argv[i]) != "--log-level") continue;
        if (i + 1 >= argc)
            return print_error("--log-level needs a value (error, warn, info, debug, off)", "--log-level", "usage", 2);
        if (const int rc = fulcrum::cli::set_log_level(argv[i + 1])) return rc;
        for (int j = i; j <= argc - 2; ++j) argv[j] = argv[j + 2];  // argv[argc] (nullptr) moves too
        argc -= 2;
        --i;
    }
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    const std::string cmd = argc > 1 ? argv[1] : "";
    if (cmd != "serve") {
        if (const int rc = take_log_level(argc, argv)) return rc;
    }
    if (cmd == "design")
        return run_spec_command(argc, argv, [](const nlohmann::json& s) { return fulcrum::requests::design(s); });
    if (cmd == "c2d")
        return run_spec_command(argc, argv, [](const nlohmann::json& s) { return fulcrum::requests::c2d(s); });
    if (cmd == "metrics") return fulcrum::cli::metrics_command(argc, argv);
    if (cmd == "identify") return identify_command(argc, argv);
    if (cmd == "simulate") return simulate_command(argc, argv);
    if (cmd == "serve") return fulcrum::cli::serve_command(argc, argv);
    if (cmd == "virtual-device") return fulcrum::cli::virtual_device_command(argc, argv);
    if (cmd == "version" || cmd == "--version") {
        if (argc > 2 && is_help_flag(argv[2])) return print_usage(kVersionUsage);
        std::cout << "fulcrum " << kVersion << "\n";
        return 0;
    }
    if (cmd == "help" || is_help_flag(cmd)) return print_usage(kUsage);
    std::cerr << kUsage;
    if (!cmd.empty()) return print_error("unknown command \"" + cmd + "\"", "command", "usage", 2);
    return 2;
}
