#include "requests/signal_request.hpp"

#include <cmath>
#include <limits>

#include "requests/design.hpp"
#include "requests/json_io.hpp"

namespace fulcrum::requests {

namespace {
constexpr double kInfinity = std::numeric_limits<double>::infinity();
const NumberRange kNonNegativeSeconds{0, kInfinity, false, false, false, " s"};
const NumberRange kPositiveSeconds{0, kInfinity, true, false, false, " s"};
const NumberRange kPositiveHz{0, 1e6, true, false, false, " Hz"};
const NumberRange kSeed{0, 4294967295.0, false, false, true, ""};
}  // namespace

core::Excitation signal_from_json(const nlohmann::json& j, const std::string& f, const std::vector<std::string>& extra_keys,
                                  const std::string& default_shape, bool allow_step) {
    if (!j.is_object()) throw RequestError(f, f + " must be an object ({\"shape\": \"prbs\", ...})", "value");
    std::vector<std::string> keys = {"shape", "amplitude", "offset", "t_start_s", "duration_s", "period_s",
                                     "f0_hz", "f1_hz",     "sweep_s", "sweep",    "band_hz",    "seed"};
    keys.insert(keys.end(), extra_keys.begin(), extra_keys.end());
    reject_unknown_keys(j, keys, f);
    core::SignalShape s;
    const std::string shape = string_in(j, "shape", default_shape, f + ".shape");
    if (shape == "step" && allow_step) s.kind = core::SignalShape::Kind::step;
    else if (shape == "square") s.kind = core::SignalShape::Kind::square;
    else if (shape == "sine") s.kind = core::SignalShape::Kind::sine;
    else if (shape == "chirp") s.kind = core::SignalShape::Kind::chirp;
    else if (shape == "prbs") s.kind = core::SignalShape::Kind::prbs;
    else
        throw RequestError(f + ".shape", std::string("shape must be ") + (allow_step ? "step, " : "") +
                                             "square, sine, chirp or prbs, got \"" + shape.substr(0, 40) + "\"",
                           "value");
    s.amplitude = number_in(j, "amplitude", 0, f + ".amplitude");
    s.offset = number_in(j, "offset", 0, f + ".offset");
    s.t_start_s = number_in(j, "t_start_s", 0, f + ".t_start_s", kNonNegativeSeconds);
    s.duration_s = number_in(j, "duration_s", kInfinity, f + ".duration_s", kPositiveSeconds);
    s.period_s = number_in(j, "period_s", 1, f + ".period_s", kPositiveSeconds);
    s.f0_hz = number_in(j, "f0_hz", 0.1, f + ".f0_hz", kPositiveHz);
    s.f1_hz = number_in(j, "f1_hz", 10, f + ".f1_hz", kPositiveHz);
    s.sweep_s = number_in(j, "sweep_s", 10, f + ".sweep_s", kPositiveSeconds);
    const std::string sweep = string_in(j, "sweep", "linear", f + ".sweep");
    if (sweep != "linear" && sweep != "log")
        throw RequestError(f + ".sweep", "sweep must be \"linear\" or \"log\", got \"" + sweep.substr(0, 40) + "\"", "value");
    s.log_sweep = sweep == "log";
    if (j.contains("band_hz")) {
        const auto& b = j["band_hz"];
        if (!b.is_array() || b.size() != 2 || !b[0].is_number() || !b[1].is_number())
            throw RequestError(f + ".band_hz", "band_hz must be [f_low, f_high] in Hz, got " + json_type(b), "value");
        s.f_low_hz = b[0].get<double>();
        s.f_high_hz = b[1].get<double>();
        if (!(s.f_low_hz > 0) || !(s.f_high_hz > s.f_low_hz) || !std::isfinite(s.f_high_hz) || s.f_high_hz > 1e6)
            throw RequestError(f + ".band_hz", "band_hz must be [f_low, f_high] with 0 < f_low < f_high <= 1e6 Hz", "value");
    }
    s.seed = static_cast<std::uint32_t>(number_in(j, "seed", 1, f + ".seed", kSeed));
    // Values first (a bad one is named with its range), then fields of another shape: refused,
    // not ignored: a chirp's f0_hz on a PRBS is a mistake.
    const auto only_for = [&](const char* key, std::initializer_list<core::SignalShape::Kind> kinds) {
        if (!j.contains(key)) return;
        for (auto k : kinds)
            if (k == s.kind) return;
        throw RequestError(f + "." + key, std::string(key) + " does not apply to a " + shape, "value");
    };
    using K = core::SignalShape::Kind;
    only_for("period_s", {K::square, K::sine});
    only_for("f0_hz", {K::chirp});
    only_for("f1_hz", {K::chirp});
    only_for("sweep_s", {K::chirp});
    only_for("sweep", {K::chirp});
    only_for("band_hz", {K::prbs});
    only_for("seed", {K::prbs});
    try {
        return core::Excitation(s);
    } catch (const core::Error& e) {
        const std::string sub = e.field() == "f_low_hz" || e.field() == "f_high_hz" ? "band_hz" : e.field();
        throw RequestError(sub.empty() ? f : f + "." + sub, e.what(), error_kind(e));
    }
}

nlohmann::json signal_json(const core::Excitation& e) {
    const core::SignalShape& s = e.shape();
    nlohmann::json j = {{"shape", core::to_string(s.kind)}, {"amplitude", s.amplitude}, {"offset", s.offset},
                        {"t_start_s", s.t_start_s}};
    if (std::isfinite(s.duration_s)) j["duration_s"] = s.duration_s;
    switch (s.kind) {
        case core::SignalShape::Kind::square:
        case core::SignalShape::Kind::sine: j["period_s"] = s.period_s; break;
        case core::SignalShape::Kind::chirp:
            j["f0_hz"] = s.f0_hz;
            j["f1_hz"] = s.f1_hz;
            j["sweep_s"] = s.sweep_s;
            j["sweep"] = s.log_sweep ? "log" : "linear";
            break;
        case core::SignalShape::Kind::prbs:
            j["band_hz"] = {s.f_low_hz, s.f_high_hz};
            j["seed"] = s.seed;
            j["order"] = e.prbs_order();
            j["clock_s"] = e.prbs_clock_s();
            j["period_s"] = e.prbs_period_s();
            break;
        default: break;
    }
    return j;
}

}  // namespace fulcrum::requests
