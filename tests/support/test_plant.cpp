#include "support/test_plant.hpp"

#include <cmath>

#include "core/control/errors.hpp"
#include "core/plants/plant_registry.hpp"

namespace fulcrum::test {

Eigen::VectorXd TestCart::derivatives(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const {
    if (x.size() != 2 || u.size() != 1) throw core::DimensionError("x", "the test cart has 2 states and 1 input");
    Eigen::VectorXd dx(2);
    dx << x(1), p_.a * x(0) - p_.b * x(1) + p_.c * u(0);
    // End stops: held at the stop while pushed into it.
    if (std::abs(x(0)) >= 1.0 && x(0) * dx(1) > 0 && x(1) * x(0) >= 0) dx << 0, 0;
    return dx;
}

core::StateSpace TestCart::linearize(const Eigen::VectorXd&, const Eigen::VectorXd&) const {
    Eigen::MatrixXd A(2, 2), B(2, 1), C(1, 2), D = Eigen::MatrixXd::Zero(1, 1);
    A << 0, 1, p_.a, -p_.b;
    B << 0, p_.c;
    C << 1, 0;
    return core::StateSpace(A, B, C, D);
}

double TestCart::energy(const Eigen::VectorXd& x) const { return 0.5 * x(1) * x(1) - 0.5 * p_.a * x(0) * x(0); }

void TestCart::enforce_limits(Eigen::VectorXd& x) const {
    if (std::abs(x(0)) > 1.0) {
        x(0) = std::copysign(1.0, x(0));
        if (x(1) * x(0) > 0) x(1) = 0;
    }
}

Eigen::VectorXd TestCart::operating_point(const std::string& name) const {
    if (name != "upright") throw core::ValueError("operating_point", "the test cart has only \"upright\"");
    return Eigen::VectorXd::Zero(2);
}

std::vector<core::PlantParameter> TestCart::parameters() const {
    return {{"a", p_.a, "1/s^2", "negative stiffness per mass"},
            {"b", p_.b, "1/s", "damping per mass"},
            {"c", p_.c, "m/(s^2 V)", "input gain"}};
}

void TestCart::set_parameter(const std::string& name, double value) {
    if (!std::isfinite(value)) throw core::ValueError("params." + name, name + " must be finite");
    if (name == "a") p_.a = value;
    else if (name == "b") p_.b = value;
    else if (name == "c" && value != 0) p_.c = value;
    else if (name == "c") throw core::ValueError("params.c", "c must not be 0 (the cart would not be controllable)");
    else throw core::ValueError("params." + name, "unknown test_cart parameter \"" + name + "\"; known: a, b, c");
}

core::PlantFacts TestCart::facts() const {
    core::PlantFacts f;
    f.swing_up_reason = "the test cart has no swing-up";
    f.default_poles = {{-4, 0}, {-5, 0}};
    f.default_Q_diag = Eigen::Vector2d(100, 1);
    f.default_R = 1.0;
    f.default_observer_poles = {{-40, 0}, {-50, 0}};
    f.presets = {{"offset", "Offset 0.2 m", "The cart 0.2 m from the centre, at rest", Eigen::Vector2d(0.2, 0)},
                 {"zero", "Zero", "At the centre, at rest", Eigen::Vector2d(0, 0)}};
    f.checks = {{"balance_time", "t_b < 3 s", "balance_time_s", 3.0, "s", "test plant"},
                {"deviation_index", "I_p < 0.01 m", "deviation_index", 0.01, "m", "test plant"}};
    return f;  // no schematic: the dashboard draws its generic one
}

void register_test_plant() {
    core::register_plant("test_cart", [](const std::string& set) -> std::unique_ptr<core::Plant> {
        if (!set.empty() && set != "default")
            throw core::ValueError("parameter_set", "the test_cart has only the \"default\" parameter set");
        return std::make_unique<TestCart>();
    });
}

}  // namespace fulcrum::test
