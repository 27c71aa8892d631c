#pragma once
// Quanser QUBE-Servo 2 rotary pendulum (seed 003), from the centre-of-mass kinematics of
// seed 003 eq. (2) (its eqs. (5), (8), (14) carry typos; docs/models.md, "QUBE").
//   x = [arm, pendulum, arm_dot, pendulum_dot]   (rad, rad/s), u = motor voltage [V]
//   pendulum = 0 upright (seed 003's theta - pi), wrapped to (-pi, pi]; both angles positive in
//   the same sense; positive volts turn the arm positive.
// With l = L_p/2, J_pp = J_p + m_p l^2 (pendulum about its pivot), a = pendulum, phi = arm:
//   M(q) = [ J_r + m_p L_r^2 + J_pp sin^2 a     -m_p L_r l cos a ]
//          [ -m_p L_r l cos a                     J_pp            ]
//   tau_m = k_t (u - k_m phi_dot) / R_m                       (inductance neglected)
//   tau1  = tau_m - b_r phi_dot - 2 J_pp sin a cos a phi_dot a_dot - m_p L_r l sin a a_dot^2
//   tau2  = -b_p a_dot + J_pp sin a cos a phi_dot^2 + m_p g l sin a
//   E     = 1/2 q_dot' M(q) q_dot + m_p g l cos a                                   [J]
// The sin^2 coefficient is that of the full rigid rod (J_pp); Quanser's published equations use
// m_p l^2 (no J_p sin^2 term), which changes neither A nor B.
// Sensors: 2048 counts/rev quadrature encoders on arm and pendulum (Quanser's specification).
// Actuator: optional motor dead zone, u_eff = 0 for dead_zone_neg_v < u < dead_zone_pos_v
// (seed 003 section 3.3). Saturation 10 V.
#include <Eigen/Dense>
#include <memory>
#include <string>
#include <vector>

#include "core/plants/plant.hpp"

namespace fulcrum::core {

// Inertia convention of both sets: Quanser's files. J_r = m_r L_r^2 / 12 is taken as the arm's
// inertia about the motor axis (Quanser labels it "about pivot"; it is the about-centre value of
// the rod) WITHOUT the pendulum, and J_p = m_p L_p^2 / 12 is the pendulum's inertia about its
// centre of mass. J_r and J_p are parameters of their own (the arm mass m_r = 0.095 kg enters
// only through J_r): changing m_p, L_r or L_p does not recompute them. (Seed 003 Table 4.6's "pivot" inertias m L^2 / 3 read physically give a quite
// different model, A(2,1) = 55.2, B(2) = 18.4; docs/models.md.)
struct QubeParams {
    double L_r = 0.085;                    // arm length, motor axis to pendulum pivot [m]
    double m_p = 0.024;                    // pendulum mass [kg]
    double L_p = 0.129;                    // pendulum length; COM at L_p / 2 [m]
    double J_r = 0.095 * 0.085 * 0.085 / 12.0;  // arm about the motor axis, without pendulum:
                                                // m_r L_r^2 / 12 with m_r = 0.095 kg [kg m^2]
    double J_p = 0.024 * 0.129 * 0.129 / 12.0;  // pendulum about its COM [kg m^2]
    double b_r = 0.0027;                   // arm viscous damping, seed 003 Table 4.6 [N m s/rad]
    double b_p = 0.000043;                 // pendulum viscous damping, seed 003 Table 4.6 [N m s/rad]
    double R_m = 8.4;                      // armature resistance [ohm]
    double k_t = 0.042;                    // torque constant [N m/A]
    double k_m = 0.042;                    // back-EMF constant [V s/rad]
    double g = 9.81;                       // [m/s^2]
    double dead_zone_pos_v = 0.0;          // motor dead zone, upper edge (0 = off) [V]
    double dead_zone_neg_v = 0.0;          // motor dead zone, lower edge, <= 0 (0 = off) [V]

    // "default": Quanser's masses, lengths, motor and inertias with seed 003's identified
    //            dampings b_r = 0.0027, b_p = 0.000043.
    // "quanser": the same with the dampings of Quanser's parameter files, b_r = 0.0015,
    //            b_p = 0.0005 (b_p "tuned heuristically"; with it a +-10 V pump tops out near 109 deg).
    // ValueError("parameter_set") for any other name.
    static QubeParams set(const std::string& name);
    static std::vector<std::string> set_names() { return {"default", "quanser"}; }
};

class Qube : public Plant {
public:
    explicit Qube(QubeParams params = QubeParams{});
    static Qube with_parameter_set(const std::string& name) { return Qube(QubeParams::set(name)); }

    const QubeParams& params() const { return p_; }

    std::string id() const override { return "qube"; }
    std::string name() const override { return "Quanser QUBE-Servo 2 rotary pendulum"; }
    Eigen::Index n() const override { return 4; }
    std::vector<std::string> state_names() const override;
    std::vector<std::string> state_units() const override;
    std::string balanced_signal() const override { return "pendulum"; }

    Eigen::VectorXd derivatives(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const override;
    void derivatives_into(const Eigen::VectorXd& x, const Eigen::VectorXd& u, Eigen::VectorXd& dx) const override;
    // Exact Jacobians (automatic differentiation); C picks arm and pendulum.
    StateSpace linearize(const Eigen::VectorXd& x0, const Eigen::VectorXd& u0) const override;
    double energy(const Eigen::VectorXd& x) const override;
    // Wraps the pendulum to (-pi, pi]; the arm is not wrapped (it has no stop in the model).
    void enforce_limits(Eigen::VectorXd& x) const override;

    // "upright" = 0; "downright": pendulum = pi (hanging), at rest.
    std::vector<std::string> operating_points() const override { return {"upright", "downright"}; }
    Eigen::VectorXd operating_point(const std::string& name) const override;

    std::vector<PlantParameter> parameters() const override;
    void set_parameter(const std::string& name, double value) override;

    std::vector<Eigen::Index> measured_states() const override { return {0, 1}; }
    Eigen::VectorXd quantization_steps() const override;
    // The dead zone, when its edges are not 0.
    Eigen::VectorXd actuate(const Eigen::VectorXd& u_volts) const override;
    bool has_input_path() const override { return true; }
    double default_saturation_v() const override { return 10.0; }

    PlantFacts facts() const override;

    std::string sensitivity_unsupported() const override { return ""; }
    void derivatives_sensitive(const Sensitivity* x, const Sensitivity& u, const Sensitivity* theta,
                               Sensitivity* dx) const override;

    std::unique_ptr<Plant> clone() const override { return std::make_unique<Qube>(*this); }

private:
    // derivatives() without a heap allocation (the integrators call it 4 times a step).
    Eigen::Vector4d rates(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const;
    QubeParams p_;
};

}  // namespace fulcrum::core
