#pragma once
// How every fulcrum subcommand writes its one JSON object to stdout.
#include <nlohmann/json.hpp>
#include <string>

namespace fulcrum::cli {

// One key per line, each value compact: a 4x4 matrix stays four short rows on one line
// instead of twenty lines of single numbers, and the output is still plain JSON.
std::string readable(const nlohmann::json& j);

// Prints {"error", "field", "kind"} and returns `code` (2: bad input, 1: internal fault).
int print_error(const std::string& message, const std::string& field, const std::string& kind, int code);

// "--help" or "-h": every command prints its usage on stdout and exits 0 (print_usage).
bool is_help_flag(const std::string& arg);
// Prints `usage` and a line end on stdout; returns 0, the exit code of --help.
int print_usage(const std::string& usage);

}  // namespace fulcrum::cli
