#include "cli/args.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>

namespace fulcrum::cli {

std::optional<double> parse_finite(const std::string& text) {
    char* end = nullptr;
    const double v = std::strtod(text.c_str(), &end);
    if (text.empty() || end != text.c_str() + text.size() || !std::isfinite(v)) return std::nullopt;
    return v;
}

std::optional<unsigned long long> parse_whole(const std::string& text, unsigned long long max) {
    // strtoull takes a leading '-' (and wraps it around), and whitespace: refused here first.
    if (text.empty() || text[0] < '0' || text[0] > '9') return std::nullopt;
    char* end = nullptr;
    errno = 0;
    const unsigned long long v = std::strtoull(text.c_str(), &end, 10);
    if (end != text.c_str() + text.size() || errno == ERANGE || v > max) return std::nullopt;
    return v;
}

std::vector<std::string> split_commas(const std::string& text) {
    std::vector<std::string> parts(1);
    for (const char c : text) {
        if (c == ',') parts.emplace_back();
        else parts.back() += c;
    }
    return parts;
}

}  // namespace fulcrum::cli
