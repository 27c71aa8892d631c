#include "requests/checks_json.hpp"

#include <cstdio>
#include <string>

namespace fulcrum::requests {

namespace {

std::string format(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.4g", v);
    return buf;
}

std::string reason(const nlohmann::json& metrics, const std::string& key) {
    const auto it = metrics.find("reasons");
    if (it != metrics.end() && it->is_object() && it->contains(key) && (*it)[key].is_string())
        return (*it)[key].get<std::string>();
    return "not computed";
}

}  // namespace

nlohmann::json evaluate_checks(const std::vector<core::SuccessCheck>& checks, const nlohmann::json& metrics) {
    nlohmann::json out = nlohmann::json::array();
    for (const auto& c : checks) {
        nlohmann::json value;
        std::string what = c.metric;
        if (c.metric.rfind("limits.", 0) == 0) {
            const std::string name = c.metric.substr(7);
            what = "max |" + name + "|";
            if (metrics.contains("limits") && metrics["limits"].contains(name))
                value = metrics["limits"][name].value("max_abs_deg", nlohmann::json());
        } else {
            if (c.metric == "balance_time_s") what = "t_b";
            if (c.metric == "deviation_index") what = "I_p";
            value = metrics.value(c.metric, nlohmann::json());
        }
        const bool defined = value.is_number();
        const bool pass = defined && value.get<double>() < c.threshold;
        const std::string unit = c.unit == "deg" ? " deg" : c.unit.empty() ? "" : " " + c.unit;
        out.push_back({{"id", c.id},
                       {"label", c.label},
                       {"metric", c.metric},
                       {"threshold", c.threshold},
                       {"unit", c.unit},
                       {"source", c.source},
                       {"pass", pass},
                       {"value", defined ? value : nlohmann::json()},
                       {"detail", defined ? what + " = " + format(value.get<double>()) + unit
                                          : "undefined: " + reason(metrics, c.metric)}});
    }
    return out;
}

}  // namespace fulcrum::requests
