#pragma once
// Arduino Mega rotary (Furuta) pendulum (seed 001): Quanser's rotary-pendulum model with the
// parameters of Listing 3.1, whose upright linearization is exactly Listing 3.2.
//   x = [arm, pendulum, arm_dot, pendulum_dot]   (rad, rad/s), u = motor voltage [V]
//   (seed 001 calls the arm theta and the pendulum alpha); pendulum = 0 upright, wrapped to
//   (-pi, pi]; positive volts turn the arm positive.
// Inertia convention (the only one that reproduces Listing 3.2's denominator
// J_p J_eq + M_p l_p^2 J_eq + J_p M_p r^2): J_eq is the arm about the motor axis WITHOUT the
// pendulum, J_p is the pendulum about its centre of mass (the listing's "about pivot" comment
// is wrong). With J_pp = J_p + M_p l_p^2 and a = pendulum, phi = arm:
//   M(q) = [ J_eq + M_p r^2 + J_pp sin^2 a    -M_p r l_p cos a ]
//          [ -M_p r l_p cos a                  J_pp             ]
//   tau_m = K_t (u - K_m phi_dot) / R_m          (no gearbox, no efficiencies, as Listing 3.2)
//   tau1  = tau_m - B_eq phi_dot - 2 J_pp sin a cos a phi_dot a_dot - M_p r l_p sin a a_dot^2
//   tau2  = -B_p a_dot + J_pp sin a cos a phi_dot^2 + M_p g l_p sin a
//   E     = 1/2 q_dot' M(q) q_dot + M_p g l_p cos a                                  [J]
// Sensors: two 14-bit SPI encoders, 2 pi / 16384 rad per count.
// Actuator (Listing 3.6): duty = max(round(|u| 255 / 12), pwm_min_offset), limited to 0..255
// (8-bit analogWrite); applied voltage = sign(u) v_supply duty / 255. Saturation 12 V.
#include <Eigen/Dense>
#include <memory>
#include <string>
#include <vector>

#include "core/plants/plant.hpp"

namespace fulcrum::core {

// Seed 001 Listing 3.1 (L_p = 0.191, J_m = 3e-5 and M_arm = 0.028 are listed but not used by
// the model; they are left out).
struct FurutaParams {
    double m_p = 0.027;       // pendulum mass M_p [kg]
    double l_p = 0.153;       // pendulum pivot to pendulum COM [m]
    double r = 0.0826;        // motor axis to pendulum pivot [m]
    double J_eq = 1.23e-4;    // arm about the motor axis, without pendulum [kg m^2]
    double J_p = 1.1e-4;      // pendulum about its COM [kg m^2]
    double B_eq = 0.0;        // arm viscous damping [N m s/rad]
    double B_p = 0.0;         // pendulum viscous damping [N m s/rad]
    double R_m = 3.3;         // armature resistance [ohm]
    double K_t = 0.02797;     // torque constant [N m/A]
    double K_m = 0.02797;     // back-EMF constant [V s/rad]
    double g = 9.81;          // [m/s^2]
    double v_supply = 12.0;   // H-bridge supply, implied by Listing 3.6's map(|u|, 0, 12, 0, 255) [V]
    double pwm_min_offset = 0.0;  // minimum duty count while driven; the seed gives no value [counts]
    double pwm_integer_map = 0.0; // 1: Arduino's integer map() (|u| truncated to whole volts first),
                                  // 0: the ideal 8-bit map (nearest count) [-]
};

class Furuta : public Plant {
public:
    explicit Furuta(FurutaParams params = FurutaParams{});

    const FurutaParams& params() const { return p_; }

    std::string id() const override { return "furuta"; }
    std::string name() const override { return "Arduino Mega rotary (Furuta) pendulum"; }
    Eigen::Index n() const override { return 4; }
    std::vector<std::string> state_names() const override;
    std::vector<std::string> state_units() const override;
    std::string balanced_signal() const override { return "pendulum"; }

    Eigen::VectorXd derivatives(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const override;
    void derivatives_into(const Eigen::VectorXd& x, const Eigen::VectorXd& u, Eigen::VectorXd& dx) const override;
    // Exact Jacobians (automatic differentiation); C picks arm and pendulum.
    StateSpace linearize(const Eigen::VectorXd& x0, const Eigen::VectorXd& u0) const override;
    double energy(const Eigen::VectorXd& x) const override;
    // Wraps the pendulum to (-pi, pi]; the arm is not wrapped.
    void enforce_limits(Eigen::VectorXd& x) const override;

    // "upright" = 0; "downright": pendulum = pi, at rest.
    std::vector<std::string> operating_points() const override { return {"upright", "downright"}; }
    Eigen::VectorXd operating_point(const std::string& name) const override;

    std::vector<PlantParameter> parameters() const override;
    void set_parameter(const std::string& name, double value) override;

    std::vector<Eigen::Index> measured_states() const override { return {0, 1}; }
    Eigen::VectorXd quantization_steps() const override;
    // Listing 3.6's PWM path; u <= 0 drives the "negative" side, so with pwm_min_offset > 0 a
    // zero command still gives -v_supply offset / 255, as on the rig.
    Eigen::VectorXd actuate(const Eigen::VectorXd& u_volts) const override;
    bool has_input_path() const override { return true; }
    double default_saturation_v() const override { return 12.0; }

    PlantFacts facts() const override;

    std::string sensitivity_unsupported() const override { return ""; }
    void derivatives_sensitive(const Sensitivity* x, const Sensitivity& u, const Sensitivity* theta,
                               Sensitivity* dx) const override;

    std::unique_ptr<Plant> clone() const override { return std::make_unique<Furuta>(*this); }

private:
    // derivatives() without a heap allocation (the integrators call it 4 times a step).
    Eigen::Vector4d rates(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const;
    FurutaParams p_;
};

}  // namespace fulcrum::core
