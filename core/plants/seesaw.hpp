#pragma once
// Quanser SEESAW-E with the IP02 cart (seed 000): a cart on a track fixed to a pivoting arm.
//   x = [x_c, theta, x_c_dot, theta_dot]   (m, rad, m/s, rad/s), u = motor voltage [V]
//   x_c along the track from its centre, positive to the right; theta counter-clockwise,
//   0 level; at theta > 0 the left end (x_c < 0) is down.
// Lagrangian of seed 000 eq. (10), generalized forces eq. (12), motor force eq. (21), with an
// optional point mass m_d fixed on the track at x_d (docs/models.md, "Seesaw"):
//   J' = J_sw + m_d (D_t^2 + x_d^2),   H = m_c D_t + m_sw D_c + m_d D_t
//   M(q) = [ m_c          -m_c D_t                  ]
//          [ -m_c D_t      J' + m_c D_t^2 + m_c x_c^2 ]
//   F_c  = alpha_u u - beta x_c_dot,  alpha_u = eta_m eta_g K_t K_g / (R_m r_mp)        [N/V]
//                                     beta    = eta_m eta_g K_t K_m K_g^2 / (R_m r_mp^2) [N s/m]
//   tau1 = F_c - B_c x_c_dot + m_c x_c theta_dot^2 - m_c g sin theta
//   tau2 = -B_sw theta_dot - 2 m_c x_c x_c_dot theta_dot - g cos theta (m_c x_c + m_d x_d)
//          + g H sin theta
//   M(q) [x_c_ddot, theta_ddot]' = [tau1, tau2]'
//   E    = 1/2 q_dot' M(q) q_dot + g (H cos theta + (m_c x_c + m_d x_d) sin theta)        [J]
// Limits: ground contact at |theta| = theta_lim (unilateral: the arm is held and the cart runs
// on the fixed incline until the contact force would pull), cart end stops at |x_c| = x_lim
// (the same, with the cart held); impacts are inelastic (enforce_limits).
// Sensors: cart encoder 2.275e-5 m/count, tilt encoder 0.0015 rad/count. Saturation 6 V (V_nom).
#include <Eigen/Dense>
#include <memory>
#include <string>
#include <vector>

#include "core/plants/plant.hpp"

namespace fulcrum::core {

// Seed 000 Tables 1 and 2 and its appendix code; SI units.
struct SeesawParams {
    double m_c = 0.75;        // cart plus cart weight M_c + M_w = 0.38 + 0.37 [kg]
    double m_sw = 3.6;        // seesaw and track [kg]
    double J_sw = 0.395;      // seesaw inertia about the PIVOT, as eq. (10) uses it [kg m^2]
    double D_t = 0.125;       // pivot to track [m]
    double D_c = 0.058;       // pivot to the seesaw's centre of gravity, CG above the pivot [m]
    double B_c = 5.4;         // cart viscous damping B_eq,w (cart with weight) [N s/m]
    double B_sw = 0.0;        // pivot viscous damping ("~0") [N m s/rad]
    double g = 9.81;          // [m/s^2]
    double eta_m = 0.69;      // motor efficiency [-]
    double eta_g = 0.90;      // gearbox efficiency [-]
    double K_t = 7.68e-3;     // motor torque constant [N m/A]
    double K_m = 7.68e-3;     // back-EMF constant K_b [V s/rad]
    double K_g = 3.71;        // planetary gearbox ratio [-]
    double R_m = 2.6;         // armature resistance [ohm]
    double r_mp = 6.35e-3;    // motor pinion radius [m]
    double m_d = 0.0;         // disturbance point mass on the track; 0 = seed 000's model [kg]
    double x_d = 0.495;       // track coordinate of m_d: the right end, L_t / 2 [m]
    double theta_lim = 12.16 * 3.14159265358979323846 / 180.0;  // ground contact, 12.16 deg [rad]
    double x_lim = 0.407;     // cart travel, T_c / 2 [m]

    double alpha_u() const;   // motor force per volt [N/V], eq. (21)
    double beta() const;      // back-EMF damping of the cart [N s/m], eq. (21)
};

class Seesaw : public Plant {
public:
    explicit Seesaw(SeesawParams params = SeesawParams{});

    const SeesawParams& params() const { return p_; }

    std::string id() const override { return "seesaw"; }
    std::string name() const override { return "Quanser SEESAW-E with IP02 cart"; }
    Eigen::Index n() const override { return 4; }
    std::vector<std::string> state_names() const override;
    std::vector<std::string> state_units() const override;
    std::string balanced_signal() const override { return "theta"; }

    // Ground contact and end stops act while the state is on them and the free motion would
    // push into them (constraint force of the right sign); otherwise the free model.
    Eigen::VectorXd derivatives(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const override;
    void derivatives_into(const Eigen::VectorXd& x, const Eigen::VectorXd& u, Eigen::VectorXd& dx) const override;
    // The free model's Jacobians (exact, automatic differentiation); C picks x_c and theta.
    StateSpace linearize(const Eigen::VectorXd& x0, const Eigen::VectorXd& u0) const override;
    double energy(const Eigen::VectorXd& x) const override;
    // Clamps theta to +-theta_lim and x_c to +-x_lim; an impact zeroes the velocity into the
    // limit and passes the impulse to the other coordinate through M(q).
    void enforce_limits(Eigen::VectorXd& x) const override;

    // "upright": theta = 0 at rest, cart where the arm balances (x_c = -m_d x_d / m_c, which
    // is 0 without the disturbance mass).
    std::vector<std::string> operating_points() const override { return {"upright"}; }
    Eigen::VectorXd operating_point(const std::string& name) const override;

    std::vector<PlantParameter> parameters() const override;
    void set_parameter(const std::string& name, double value) override;

    std::vector<Eigen::Index> measured_states() const override { return {0, 1}; }
    Eigen::VectorXd quantization_steps() const override;
    double default_saturation_v() const override { return 6.0; }

    PlantFacts facts() const override;

    std::unique_ptr<Plant> clone() const override { return std::make_unique<Seesaw>(*this); }

private:
    // derivatives() without a heap allocation (the integrators call it 4 times a step).
    Eigen::Vector4d rates(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const;
    // The parameter products of the free model that do not depend on the state, computed
    // once per parameter set (constructor, set_parameter) instead of in every rates() call;
    // seesaw.cpp evaluates each exactly as the generic free model does (same values).
    struct Coefficients {
        double alpha_u, beta, M12, M12_sq, M22_0, m_c_g, two_m_c, m_d_x_d, g_H, neg_B_sw;
    };
    static Coefficients coefficients(const SeesawParams& p);
    // The free model's rates on k_ (rates() adds the contacts).
    Eigen::Vector4d free_rates(const Eigen::Vector4d& x, double u) const;
    SeesawParams p_;
    Coefficients k_;
};

}  // namespace fulcrum::core
