#include "requests/checks_json.hpp"

#include <cstdio>
#include <string>
#include <tuple>
#include <utility>

#include "core/constants.hpp"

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

// metrics[a][b][c] or null.
nlohmann::json at_path(const nlohmann::json& j, std::initializer_list<std::string> keys) {
    const nlohmann::json* p = &j;
    for (const auto& k : keys) {
        if (!p->is_object() || !p->contains(k)) return nullptr;
        p = &(*p)[k];
    }
    return *p;
}

struct Reading {
    nlohmann::json value;   // a number or null
    std::string what;       // "t_b", "max |arm|", "RMS-4 spread of pendulum"
    std::string reason_key;
};

Reading read(const core::SuccessCheck& c, const nlohmann::json& metrics) {
    if (c.metric.rfind("limits.", 0) == 0) {
        const std::string name = c.metric.substr(7);
        return {at_path(metrics, {"limits", name, "max_abs_deg"}), "max |" + name + "|", c.metric};
    }
    if (c.metric.rfind("spread.", 0) == 0) {
        const std::string rest = c.metric.substr(7);
        const auto dot = rest.rfind('.');
        const std::string signal = rest.substr(0, dot), kind = dot == std::string::npos ? "" : rest.substr(dot + 1);
        nlohmann::json v = at_path(metrics, {"spread", signal, kind});
        if (v.is_number() && c.unit == "deg") v = v.get<double>() / kDegree;
        const std::string name = kind == "rms4" ? "RMS-4" : kind == "rms6" ? "RMS-6" : kind;
        return {v, name + " spread of " + signal, "spread." + signal};
    }
    if (c.metric == "stays_balanced")
        return {at_path(metrics, {"after_balance", "time_out_of_band_s"}), "time out of the band after t_b",
                "after_balance.time_out_of_band_s"};
    std::string what = c.metric;
    if (c.metric == "balance_time_s") what = "t_b";
    if (c.metric == "deviation_index") what = "I_p";
    return {metrics.value(c.metric, nlohmann::json()), what, c.metric};
}

// The stays-balanced check's verdict and its sentence: how long the signal was out of the band
// after t_b, when it first left, and where it ended.
std::pair<bool, std::string> stays_balanced(const core::SuccessCheck& c, const nlohmann::json& metrics, double out_s) {
    const nlohmann::json& stay = metrics.at("after_balance");
    const bool at_end = stay.value("in_band_at_end", false);
    const std::string unit = metrics.value("signal_unit", std::string());
    const std::string band = "+-" + format(metrics.value("band", 0.0)) + (unit.empty() ? "" : " " + unit) + " band";
    const std::string of = " of the " + format(stay.value("duration_s", 0.0)) + " s after t_b";
    if (stay.value("exits", 0) == 0) return {true, "never left the " + band + of};
    std::string text = "out of the " + band + " for " + format(out_s) + " s" + of;
    const nlohmann::json first = stay.value("first_exit_s", nlohmann::json());
    if (first.is_number()) text += " (first left at t = " + format(first.get<double>()) + " s, " +
                                   std::to_string(stay.value("exits", 0)) + (stay.value("exits", 0) == 1 ? " time)" : " times)");
    if (!at_end) text += "; outside the band at the end of the run";
    return {out_s <= c.threshold && at_end, text};
}

}  // namespace

nlohmann::json evaluate_checks(const std::vector<core::SuccessCheck>& checks, const nlohmann::json& metrics) {
    nlohmann::json out = nlohmann::json::array();
    for (const auto& c : checks) {
        const Reading r = read(c, metrics);
        const bool defined = r.value.is_number();
        bool pass = defined && r.value.get<double>() < c.threshold;
        const std::string unit = c.unit.empty() ? "" : " " + c.unit;
        std::string detail = defined ? r.what + " = " + format(r.value.get<double>()) + unit
                                     : "undefined: " + reason(metrics, r.reason_key);
        if (defined && c.metric == "stays_balanced") std::tie(pass, detail) = stays_balanced(c, metrics, r.value.get<double>());
        out.push_back({{"id", c.id},
                       {"label", c.label},
                       {"metric", c.metric},
                       {"threshold", c.threshold},
                       {"unit", c.unit},
                       {"source", c.source},
                       {"pass", pass},
                       {"value", defined ? r.value : nlohmann::json()},
                       {"detail", detail}});
    }
    return out;
}

nlohmann::json verdict_json(const nlohmann::json& evaluated) {
    nlohmann::json failed = nlohmann::json::array();
    std::string text;
    for (const auto& c : evaluated)
        if (c.value("pass", false) != true) {
            failed.push_back(c.value("id", ""));
            text += (text.empty() ? "" : "; ") + c.value("label", std::string()) + ": " + c.value("detail", std::string());
        }
    if (evaluated.empty())
        return {{"result", "none"}, {"failed", failed}, {"text", "no checks for this run"}};
    if (failed.empty())
        return {{"result", "pass"}, {"failed", failed},
                {"text", "all " + std::to_string(evaluated.size()) + " checks pass"}};
    return {{"result", "fail"}, {"failed", failed},
            {"text", std::to_string(failed.size()) + " of " + std::to_string(evaluated.size()) + " checks fail: " + text}};
}

}  // namespace fulcrum::requests
