#include "core/runtime/swing_up.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "core/control/errors.hpp"

namespace fulcrum::core {

double swing_up_pump(const SwingUpConfig& s, double E, double E_r, double pd_h) {
    const double dir = (pd_h > 0) - (pd_h < 0);
    const double push = dir == 0 ? 1.0 : dir;  // at rest: start the swing
    return std::clamp(s.k_e * (E_r - E) * push, -s.a_max, s.a_max);
}

namespace {

class SwingUp : public Controller {
public:
    SwingUp(StateFeedbackConfig balance, SwingUpConfig s, std::unique_ptr<StateEstimator> est, const Plant& plant,
            double Ts, Eigen::Index y_pendulum)
        : catch_rad_(balance.catch_rad), s_(s), y_pendulum_(y_pendulum),
          balance_(widened(std::move(balance), s), std::move(est), Ts), plant_(plant.clone()),
          probe_u_(Eigen::VectorXd::Zero(plant.m())) {}

    void reset(const Eigen::VectorXd& y0) override {
        y_ = y0;
        y_raw_prev_ = y0;
        balance_.reset(y0);
        balancing_ = false;
        mode_ = 2;
    }

    const Eigen::VectorXd& update(double t, const Eigen::VectorXd& y, const Eigen::VectorXd& u_prev) override {
        // Unwrap the measured pendulum angle: the rig reports it in (-pi, pi], and a velocity
        // filter would read the jump at the hanging position as a 2 pi step.
        if (y_.size() != y.size()) reset(y);
        for (Eigen::Index i = 0; i < y.size(); ++i) {
            if (i == y_pendulum_) y_(i) += wrap_pi(y(i) - y_raw_prev_(i));
            else y_(i) = y(i);
        }
        y_raw_prev_ = y;
        x_ = balance_.estimator().update(y_, u_prev);
        x_(s_.pendulum) = wrap_pi(x_(s_.pendulum));
        balance_.compute(t, x_);  // also records the estimate

        const double p = x_(s_.pendulum), pd = x_(s_.pendulum_dot);
        const bool in_catch = std::abs(wrap_pi(p - balance_.config().x_op(s_.pendulum))) <= catch_rad_ &&
                              (s_.max_catch_speed <= 0 || std::abs(pd) <= s_.max_catch_speed);
        if (balance_.mode() != 1) balancing_ = false;  // left the release range
        else if (in_catch) balancing_ = true;
        if (balancing_) {
            mode_ = 1;
            return balance_.output();
        }
        mode_ = 2;
        // The input's effect on the arm's and the pendulum's accelerations here, by the plant
        // model: their ratio h = d(pendulum_ddot)/d(arm_ddot) decides which way to push,
        // whatever the rig's sign conventions (003 eq. 47 printed the wrong one for Fulcrum's).
        probe_u_.setZero();
        const Eigen::VectorXd d0 = plant_->derivatives(x_, probe_u_);
        probe_u_.setOnes();
        const Eigen::VectorXd d1 = plant_->derivatives(x_, probe_u_);
        const double g_arm = d1(s_.arm_dot) - d0(s_.arm_dot);
        const double g_pend = d1(s_.pendulum_dot) - d0(s_.pendulum_dot);
        const double h = g_pend / g_arm;
        const double E = 0.5 * s_.J_pivot * pd * pd + s_.mgl * (1.0 + std::cos(p));
        const double Er = 2.0 * s_.mgl * s_.energy_ratio;
        const double a = swing_up_pump(s_, E, Er, pd * h) - s_.k_arm * x_(s_.arm) - s_.k_arm_dot * x_(s_.arm_dot);
        Eigen::VectorXd& u = balance_.output();
        if (s_.voltage == SwingUpConfig::Voltage::model)
            u.setConstant((a / s_.arm_radius - d0(s_.arm_dot)) / g_arm);
        else
            u.setConstant(s_.volts_per_accel * a + s_.backemf_v_per_rad_s * x_(s_.arm_dot));
        return u;
    }
    const Eigen::VectorXd& estimate() const override { return balance_.estimate(); }
    int mode() const override { return mode_; }

private:
    // The balance controller's own range is the release range: the catch is checked here.
    static StateFeedbackConfig widened(StateFeedbackConfig c, const SwingUpConfig& s) {
        c.catch_rad = std::max(c.catch_rad, s.release_rad);
        return c;
    }

    double catch_rad_;
    SwingUpConfig s_;
    Eigen::Index y_pendulum_;
    StateFeedback balance_;
    std::unique_ptr<Plant> plant_;
    Eigen::VectorXd probe_u_, y_, y_raw_prev_, x_;
    bool balancing_ = false;
    int mode_ = 2;
};

}  // namespace

std::unique_ptr<Controller> make_swing_up(StateFeedbackConfig balance, SwingUpConfig swing,
                                          std::unique_ptr<StateEstimator> estimator, const Plant& plant, double Ts) {
    if (balance.catch_rad <= 0)
        throw ValueError("controller.catch_deg", "swing-up needs a catch range > 0 (e.g. 5 deg) for the balance switch");
    if (!(swing.a_max >= 0) || !(swing.k_e >= 0))
        throw ValueError("controller.swing_up", "swing-up needs k_e >= 0 and a_max >= 0");
    if (swing.voltage == SwingUpConfig::Voltage::model && !(swing.arm_radius > 0))
        throw ValueError("controller.swing_up.arm_radius", "the arm radius must be > 0");
    // Only the differentiating estimators get the unwrapped angle: the model-based observers
    // work in deviations from the operating point and need it wrapped.
    Eigen::Index y_pendulum = -1;
    const std::string kind = estimator->kind();
    const auto measured = plant.measured_states();
    for (std::size_t i = 0; i < measured.size(); ++i)
        if (measured[i] == swing.pendulum && (kind == "high_pass" || kind == "finite_difference")) y_pendulum = static_cast<Eigen::Index>(i);
    return std::make_unique<SwingUp>(std::move(balance), swing, std::move(estimator), plant, Ts, y_pendulum);
}

}  // namespace fulcrum::core
