#include "core/runtime/estimator.hpp"

#include <cmath>

#include "core/control/checks.hpp"
#include "core/control/discretize.hpp"
#include "core/control/errors.hpp"
#include "core/control/observer.hpp"
#include "core/control/place.hpp"

namespace fulcrum::core {

namespace {

class Differentiating : public StateEstimator {
public:
    Differentiating(Eigen::Index n, std::vector<Eigen::Index> measured, std::vector<Eigen::Index> velocity_of,
                    double Ts, double w)
        : measured_(std::move(measured)), velocity_of_(std::move(velocity_of)), Ts_(Ts), w_(w),
          x_(Eigen::VectorXd::Zero(n)), y_prev_(Eigen::VectorXd::Zero(static_cast<Eigen::Index>(measured_.size()))) {
        require_positive("dt_s", Ts);
        if (w > 0)
            for (std::size_t i = 0; i < measured_.size(); ++i) filters_.emplace_back(w, Ts);
    }
    void reset(const Eigen::VectorXd& y0) override {
        x_.setZero();
        for (std::size_t i = 0; i < measured_.size(); ++i) x_(measured_[i]) = y0(static_cast<Eigen::Index>(i));
        y_prev_ = y0;
        for (std::size_t i = 0; i < filters_.size(); ++i) filters_[i].reset(y0(static_cast<Eigen::Index>(i)));
    }
    const Eigen::VectorXd& update(const Eigen::VectorXd& y, const Eigen::VectorXd&) override {
        for (std::size_t i = 0; i < measured_.size(); ++i) {
            const Eigen::Index k = static_cast<Eigen::Index>(i);
            x_(measured_[i]) = y(k);
            if (velocity_of_[i] < 0) continue;
            x_(velocity_of_[i]) = filters_.empty() ? (y(k) - y_prev_(k)) / Ts_ : filters_[i].update(y(k));
        }
        y_prev_ = y;
        return x_;
    }
    std::string kind() const override { return w_ > 0 ? "high_pass" : "finite_difference"; }

private:
    std::vector<Eigen::Index> measured_, velocity_of_;
    double Ts_, w_;
    Eigen::VectorXd x_, y_prev_;
    std::vector<DerivativeFilter> filters_;
};

// Current observer (Franklin, Powell & Workman, "Digital Control of Dynamic Systems",
// section 8.2): the estimate at k already uses y[k], so the controller sees no extra delay.
class CurrentObserver : public StateEstimator {
public:
    CurrentObserver(const StateSpace& d, Eigen::VectorXd x_op, Eigen::VectorXd u_op, Eigen::MatrixXd M,
                    std::string kind)
        : Ad_(d.A), Bd_(d.B), C_(d.C), M_(std::move(M)), x_op_(std::move(x_op)), u_op_(std::move(u_op)),
          y_op_(C_ * x_op_), dx_(Eigen::VectorXd::Zero(d.n())), x_(x_op_), kind_(std::move(kind)) {}
    void reset(const Eigen::VectorXd& y0) override {
        // Measured states from y0, the rest at the operating point: the least-squares start.
        dx_ = C_.completeOrthogonalDecomposition().solve(y0 - y_op_);
        x_ = x_op_ + dx_;
    }
    const Eigen::VectorXd& update(const Eigen::VectorXd& y, const Eigen::VectorXd& u_prev) override {
        const Eigen::VectorXd bar = Ad_ * dx_ + Bd_ * (u_prev - u_op_);
        dx_ = bar + M_ * (y - y_op_ - C_ * bar);
        x_ = x_op_ + dx_;
        return x_;
    }
    std::string kind() const override { return kind_; }

private:
    Eigen::MatrixXd Ad_, Bd_, C_, M_;
    Eigen::VectorXd x_op_, u_op_, y_op_, dx_, x_;
    std::string kind_;
};

}  // namespace

std::unique_ptr<StateEstimator> make_finite_difference(Eigen::Index n, std::vector<Eigen::Index> measured,
                                                       std::vector<Eigen::Index> velocity_of, double Ts) {
    return std::make_unique<Differentiating>(n, std::move(measured), std::move(velocity_of), Ts, 0.0);
}

std::unique_ptr<StateEstimator> make_high_pass(Eigen::Index n, std::vector<Eigen::Index> measured,
                                               std::vector<Eigen::Index> velocity_of, double Ts, double w_rad_s) {
    require_positive("estimator.cutoff_rad_s", w_rad_s);
    return std::make_unique<Differentiating>(n, std::move(measured), std::move(velocity_of), Ts, w_rad_s);
}

std::unique_ptr<StateEstimator> make_luenberger(const StateSpace& model, const Eigen::VectorXd& x_op,
                                                const Eigen::VectorXd& u_op, double Ts,
                                                const std::vector<std::complex<double>>& poles_s) {
    const StateSpace d = c2d(model, Ts);
    // Continuous observer poles map to z = e^(s Ts); the error obeys e+ = (I - M C) Ad e,
    // whose eigenvalues are those of Ad' - (C Ad)' M' (the dual placement).
    std::vector<std::complex<double>> z;
    for (const auto& s : poles_s) z.push_back(std::exp(s * Ts));
    Eigen::MatrixXd M;
    try {
        M = place(d.A.transpose(), (d.C * d.A).transpose(), z).K.transpose();
    } catch (const Error& e) {
        throw ValueError("estimator.poles", std::string("cannot place the observer poles: ") + e.what());
    }
    return std::make_unique<CurrentObserver>(d, x_op, u_op, std::move(M), "luenberger");
}

std::unique_ptr<StateEstimator> make_kalman(const StateSpace& model, const Eigen::VectorXd& x_op,
                                            const Eigen::VectorXd& u_op, double Ts, const Eigen::MatrixXd& Qn,
                                            const Eigen::MatrixXd& Rn) {
    const StateSpace d = c2d(model, Ts);
    DiscreteKalmanResult k;
    try {
        k = dlqe(d.A, Eigen::MatrixXd(), d.C, Qn, Rn);
    } catch (const Error& e) {
        throw ValueError("estimator", std::string("cannot design the Kalman filter: ") + e.what());
    }
    return std::make_unique<CurrentObserver>(d, x_op, u_op, k.M_filter, "kalman");
}

}  // namespace fulcrum::core
