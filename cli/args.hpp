#pragma once
// Command-line arguments, the parts every fulcrum subcommand shares: the error a bad argument
// becomes ({"error", "field", "kind"} on stdout, exit 2) and the number checks behind it.
#include <optional>
#include <string>
#include <vector>

namespace fulcrum::cli {

// A bad argument: `message` names the flag and the reason, `field` the flag without its
// dashes, `kind` one of value / usage / missing / input.
struct ArgError {
    std::string message, field, kind;
};

// The whole text as a finite number (strtod's syntax); nullopt for anything else, trailing
// characters, inf and nan included.
std::optional<double> parse_finite(const std::string& text);
// The whole text as a whole number 0 .. max (decimal, no sign); nullopt for anything else.
std::optional<unsigned long long> parse_whole(const std::string& text, unsigned long long max);
// "a,b,,c" -> {"a", "b", "", "c"}; "" -> {""}.
std::vector<std::string> split_commas(const std::string& text);

}  // namespace fulcrum::cli
