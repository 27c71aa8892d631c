#pragma once
// Bodies for the import route (POST /api/runs/import) the server tests send.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>

namespace fulcrum::test {

// A logger's file of the Qube: time in ms, the arm in degrees, the pendulum in rad, volts;
// `rows` rows of fixed-width numbers (about 40 bytes a row).
inline std::string logger_csv(std::int64_t rows) {
    std::string out = "time_ms,arm_deg,pend_rad,volts\n";
    out.reserve(static_cast<std::size_t>(rows) * 44 + 64);
    char line[96];
    for (std::int64_t k = 0; k < rows; ++k) {
        const double t = static_cast<double>(k);
        std::snprintf(line, sizeof line, "%.3f,%.6f,%.9f,%.4f\n", t, 10.0 * std::sin(t * 1e-3),
                      0.05 * std::cos(t * 2e-3), std::sin(t * 5e-3));
        out += line;
    }
    return out;
}

// The body of POST /api/runs/import for such a file, its columns and units mapped.
inline nlohmann::json logger_import(const std::string& csv, const std::string& name = "logged") {
    return {{"plant", "qube"},
            {"name", name},
            {"file", name + ".csv"},
            {"csv", csv},
            {"columns",
             {{"t", "time_ms"}, {"outputs", {{"arm", "arm_deg"}, {"pendulum", "pend_rad"}}}, {"input", "volts"}}},
            {"units", {{"time_ms", "ms"}, {"arm_deg", "deg"}}}};
}

}  // namespace fulcrum::test
