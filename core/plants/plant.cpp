#include "core/plants/plant.hpp"

#include <cmath>

#include "core/control/errors.hpp"

namespace fulcrum::core {

double wrap_pi(double a) {
    a = std::remainder(a, 2.0 * M_PI);
    return a <= -M_PI ? a + 2.0 * M_PI : a;
}

std::vector<std::pair<std::string, double>> limit_checks_deg(const PlantFacts& facts) {
    std::vector<std::pair<std::string, double>> out;
    for (const auto& c : facts.checks)
        if (c.metric.rfind("limits.", 0) == 0) out.emplace_back(c.metric.substr(7), c.threshold);
    return out;
}

void Plant::derivatives_sensitive(const Sensitivity*, const Sensitivity&, const Sensitivity*, Sensitivity*) const {
    throw ValueError("plant", sensitivity_unsupported());
}

}  // namespace fulcrum::core
