#include "cli/output.hpp"

#include <iostream>

namespace fulcrum::cli {

std::string readable(const nlohmann::json& j) {
    if (!j.is_object() || j.empty()) return j.dump();
    std::string out = "{\n";
    bool first = true;
    for (const auto& item : j.items()) {
        if (!first) out += ",\n";
        first = false;
        out += "  " + nlohmann::json(item.key()).dump() + ": " + item.value().dump();
    }
    return out + "\n}";
}

int print_error(const std::string& message, const std::string& field, const std::string& kind, int code) {
    nlohmann::json e = {{"error", message}, {"field", field}};
    if (!kind.empty()) e["kind"] = kind;
    std::cout << readable(e) << "\n";
    return code;
}

bool is_help_flag(const std::string& arg) { return arg == "--help" || arg == "-h"; }

int print_usage(const std::string& usage) {
    std::cout << usage;
    if (usage.empty() || usage.back() != '\n') std::cout << "\n";
    std::cout.flush();
    return 0;
}

}  // namespace fulcrum::cli
