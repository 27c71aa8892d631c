#include "core/constants.hpp"
#include "requests/metrics_json.hpp"

#include <cmath>

#include "core/control/errors.hpp"
#include "requests/design.hpp"

namespace fulcrum::requests {

namespace {


// Sets j[key] to the value, or to null with reasons[reason_key] = why.
void put(nlohmann::json& j, const std::string& key, const core::Metric& m, nlohmann::json& reasons,
         const std::string& reason_key) {
    if (m.defined()) {
        j[key] = *m.value;
    } else {
        j[key] = nullptr;
        reasons[reason_key] = m.reason;
    }
}

std::string names_of(const std::map<std::string, Eigen::VectorXd>& signals) {
    std::string s;
    for (const auto& kv : signals) s += (s.empty() ? "" : ", ") + kv.first;
    return s;
}

void check_limit_names(const std::map<std::string, double>& limits,
                       const std::map<std::string, Eigen::VectorXd>& signals) {
    for (const auto& kv : limits)
        if (!signals.count(kv.first))
            throw RequestError("limits", "limit on unknown signal '" + kv.first + "'; signals: " + names_of(signals),
                               "value");
}

}  // namespace

nlohmann::json run_metrics_json(const core::SignalRef& t, const std::map<std::string, Eigen::VectorXd>& signals,
                                const std::string& balanced_signal, const RunMetricsOptions& options) {
    const auto it = signals.find(balanced_signal);
    if (it == signals.end())
        throw RequestError("signal", "unknown signal '" + balanced_signal + "'; signals: " + names_of(signals), "value");
    for (const auto& kv : signals) core::validate_signal(t, kv.second, "t", kv.first);
    check_limit_names(options.limits, signals);
    check_limit_names(options.limits_deg, signals);
    for (const auto& kv : options.limits)
        if (!std::isfinite(kv.second) || !(kv.second > 0))
            throw core::ValueError("limits", "limit on '" + kv.first + "' must be a finite number > 0");
    for (const auto& kv : options.limits_deg)
        if (!std::isfinite(kv.second) || !(kv.second > 0))
            throw core::ValueError("limits", "limit on '" + kv.first + "' must be a finite number of degrees > 0");

    const Eigen::VectorXd& y = it->second;
    nlohmann::json out = nlohmann::json::object();
    nlohmann::json reasons = nlohmann::json::object();
    out["signal"] = balanced_signal;
    out["band"] = options.band;
    out["window_s"] = options.window_s;

    const core::Metric t_b = core::balance_time(t, y, options.band);
    const core::Metric I_p = core::deviation_index(t, y, t_b, options.window_s);
    put(out, "balance_time_s", t_b, reasons, "balance_time_s");
    put(out, "deviation_index", I_p, reasons, "deviation_index");

    const double t_end = t(t.size() - 1);
    const std::string no_tb = "no balance time: " + t_b.reason;
    put(out, "max_abs_after_balance", t_b.defined() ? core::max_abs(t, y, *t_b.value) : core::Metric::undefined(no_tb),
        reasons, "max_abs_after_balance");
    // Whether the balanced signal stayed in the band after t_b (t_b alone is a first entry:
    // a seesaw swinging through level onto its other stop has one too).
    nlohmann::json stay = nlohmann::json::object();
    if (t_b.defined()) {
        const core::BandStay bs = core::band_stay(t, y, options.band, *t_b.value);
        put(stay, "time_out_of_band_s", bs.time_out_s, reasons, "after_balance.time_out_of_band_s");
        put(stay, "longest_out_of_band_s", bs.longest_out_s, reasons, "after_balance.longest_out_of_band_s");
        stay["first_exit_s"] = bs.first_exit_s.defined() ? nlohmann::json(*bs.first_exit_s.value) : nlohmann::json();
        stay["exits"] = bs.exits;
        stay["in_band_at_end"] = bs.in_band_at_end ? nlohmann::json(*bs.in_band_at_end) : nlohmann::json();
        stay["duration_s"] = bs.duration_s;
    } else {
        const core::Metric u = core::Metric::undefined(no_tb);
        put(stay, "time_out_of_band_s", u, reasons, "after_balance.time_out_of_band_s");
        put(stay, "longest_out_of_band_s", u, reasons, "after_balance.longest_out_of_band_s");
        stay["first_exit_s"] = nullptr;
        stay["exits"] = nullptr;
        stay["in_band_at_end"] = nullptr;
        stay["duration_s"] = nullptr;
    }
    out["after_balance"] = stay;
    out["spread_window_s"] = t_b.defined() ? nlohmann::json::array({*t_b.value, t_end}) : nlohmann::json(nullptr);

    nlohmann::json spread = nlohmann::json::object();
    for (const auto& kv : signals) {
        nlohmann::json s = nlohmann::json::object();
        if (t_b.defined()) {
            const core::Spreads sp = core::spreads(t, kv.second, *t_b.value);
            put(s, "mean", sp.mean, reasons, "spread." + kv.first);
            put(s, "rms4", sp.rms4, reasons, "spread." + kv.first);
            put(s, "rms6", sp.rms6, reasons, "spread." + kv.first);
        } else {
            const core::Metric u = core::Metric::undefined(no_tb);
            for (const char* k : {"mean", "rms4", "rms6"}) put(s, k, u, reasons, "spread." + kv.first);
        }
        spread[kv.first] = s;
    }
    out["spread"] = spread;

    if (!options.limits.empty() || !options.limits_deg.empty()) {
        nlohmann::json limits = nlohmann::json::object();
        auto check = [&](const std::string& name, double limit, bool degrees) {
            nlohmann::json c = nlohmann::json::object();
            const double lim = degrees ? limit * kPi / 180.0 : limit;
            c["limit"] = lim;
            if (degrees) c["limit_deg"] = limit;
            const core::Metric m = t_b.defined() ? core::max_abs(t, signals.at(name), *t_b.value)
                                                 : core::Metric::undefined(no_tb);
            put(c, "max_abs", m, reasons, "limits." + name);
            if (degrees) c["max_abs_deg"] = m.defined() ? nlohmann::json(*m.value * 180.0 / kPi) : nlohmann::json(nullptr);
            c["pass"] = m.defined() ? nlohmann::json(*m.value <= lim) : nlohmann::json(nullptr);
            limits[name] = c;
        };
        for (const auto& kv : options.limits) check(kv.first, kv.second, false);
        for (const auto& kv : options.limits_deg) check(kv.first, kv.second, true);
        out["limits"] = limits;
    }
    out["reasons"] = reasons;
    return out;
}

}  // namespace fulcrum::requests
