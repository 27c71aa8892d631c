#include "core/plants/plant_support.hpp"

#include <cmath>
#include <cstdio>

#include "core/control/checks.hpp"

namespace fulcrum::core::plant_support {

void check_value(const char* name, Domain domain, double v) {
    const std::string field = std::string("params.") + name;
    auto fail = [&](const char* rule) {
        char got[32];
        std::snprintf(got, sizeof got, "%.6g", v);  // -1, not -1.000000
        throw ValueError(field, field + " must be " + rule + ", got " + got);
    };
    if (!std::isfinite(v)) throw ValueError(field, field + " must be a finite number");
    switch (domain) {
        case Domain::Positive: if (!(v > 0.0)) fail("> 0"); break;
        case Domain::NonNegative: if (v < 0.0) fail(">= 0"); break;
        case Domain::NonPositive: if (v > 0.0) fail("<= 0"); break;
        case Domain::Finite: break;
        case Domain::Fraction: if (!(v > 0.0 && v <= 1.0)) fail("in (0, 1]"); break;
        case Domain::Angle: if (!(v > 0.0 && v < M_PI / 2)) fail("in (0, pi/2) rad"); break;
        case Domain::Duty: if (v < 0.0 || v > 255.0 || v != std::floor(v)) fail("a whole number of counts in 0..255"); break;
        case Domain::Flag: if (v != 0.0 && v != 1.0) fail("0 or 1"); break;
    }
}

Eigen::VectorXd rotary_operating_point(const std::string& name, const std::string& plant) {
    Eigen::VectorXd x = Eigen::VectorXd::Zero(4);
    if (name == "upright") return x;
    if (name == "downright") {
        x(1) = M_PI;
        return x;
    }
    throw ValueError("operating_point",
                     "unknown operating point \"" + name + "\" for the " + plant + "; known: upright, downright");
}

void check_sizes(const Eigen::VectorXd& x, const Eigen::VectorXd& u) {
    require_shape("x", x, 4, 1);
    require_finite("x", x);
    require_shape("u", u, 1, 1);
    require_finite("u", u);
}

SuccessCheck stays_balanced_check(const std::string& signal) {
    // t_b (seed 000) is the first entry into the band and says nothing of what follows: a
    // seesaw that swings through level onto its other stop has one. This check asks that the
    // balanced signal stay in the band after it. The allowance (0.5 s in all) lets a loop
    // overshoot out of the band once after its first entry, as seed 000's balanced runs
    // settle; a rig that falls over stays out for the rest of the run.
    return {"stays_balanced", "|" + signal + "| stays in the balance band after t_b (out of it 0.5 s at most, in it at the end)",
            "stays_balanced", kStaysBalancedAllowanceS, "s", "t_b's band (seed 000), held after t_b"};
}

PlantFacts rotary_facts(const Plant& plant) {
    PlantFacts f;
    f.wrapped_states = {1};
    f.catch_applies = true;
    f.default_catch_deg = 20.0;
    Eigen::VectorXd tilt = plant.operating_point("upright");
    tilt(1) = 0.1;
    f.presets = {
        {"tilt", "Tilt 0.1 rad", "Near upright: the pendulum tilted by 0.1 rad (5.7 deg), within reach of a balance controller",
         tilt},
        {"down", "Hanging down",
         "Seeds 001/003 swing-up start: the pendulum hanging down (operating point \"downright\", pendulum = pi rad); "
         "needs swing-up in the controller",
         plant.operating_point("downright")},
        {"zero", "Zero", "The upright operating point: every state 0 (nothing to correct)", plant.operating_point("upright")},
    };
    f.checks = {stays_balanced_check("pendulum")};
    return f;
}

}  // namespace fulcrum::core::plant_support
