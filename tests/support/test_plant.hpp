#pragma once
// A plant that exists only in the tests: a cart on a rail driven toward instability by a
// spring of negative stiffness, with the rest of what a plant declares. It proves that the
// request layer, the server and the dashboard handle a new rig with no change outside it:
// register_test_plant() is the one registry line such a rig needs.
//   x = [p, v]  (m, m/s), u [V]
//   dp/dt = v,  dv/dt = a p - b v + c u      (a > 0: open-loop pole at +sqrt(a) for b = 0)
//   E = v^2 / 2 - a p^2 / 2  [J/kg], constant for b = 0 and u = 0
//   measured: p, quantized to 1e-4 m; |p| <= 1 m (end stops, inelastic); saturation 5 V.
#include "core/plants/plant.hpp"

namespace fulcrum::test {

struct TestCartParams {
    double a = 4.0;  // negative stiffness per mass [1/s^2]
    double b = 0.5;  // damping per mass [1/s]
    double c = 2.0;  // input gain [m/(s^2 V)]
};

class TestCart final : public core::Plant {
public:
    explicit TestCart(TestCartParams p = {}) : p_(p) {}
    std::string id() const override { return "test_cart"; }
    std::string name() const override { return "Test cart (tests only)"; }
    Eigen::Index n() const override { return 2; }
    std::vector<std::string> state_names() const override { return {"p", "v"}; }
    std::vector<std::string> state_units() const override { return {"m", "m/s"}; }
    std::string balanced_signal() const override { return "p"; }
    Eigen::VectorXd derivatives(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const override;
    core::StateSpace linearize(const Eigen::VectorXd& x0, const Eigen::VectorXd& u0) const override;
    double energy(const Eigen::VectorXd& x) const override;
    void enforce_limits(Eigen::VectorXd& x) const override;
    std::vector<std::string> operating_points() const override { return {"upright"}; }
    Eigen::VectorXd operating_point(const std::string& name) const override;
    std::vector<core::PlantParameter> parameters() const override;
    void set_parameter(const std::string& name, double value) override;
    std::vector<Eigen::Index> measured_states() const override { return {0}; }
    Eigen::VectorXd quantization_steps() const override { return Eigen::VectorXd::Constant(1, 1e-4); }
    double default_saturation_v() const override { return 5.0; }
    core::PlantFacts facts() const override;
    std::unique_ptr<core::Plant> clone() const override { return std::make_unique<TestCart>(*this); }

private:
    TestCartParams p_;
};

// Registers "test_cart" (idempotent).
void register_test_plant();

}  // namespace fulcrum::test
