#include "core/control/filters.hpp"

#include <cmath>

#include "core/control/checks.hpp"
#include "core/control/errors.hpp"

namespace fulcrum::core {

// Seed 003, eq. (33): the derivative is taken through the high-pass w s/(s + w), i.e. d/dt
// followed by a first-order low-pass at w, so measurement noise above w is not amplified
// without bound. Realization dz/dt = -w z + y, v = -w^2 z + w y:
//   C (sI - A)^-1 B + D = -w^2/(s + w) + w = w s/(s + w).
// Discretized by c2d (default Tustin: stable for every w Ts, and its DC gain is exactly
// H(0) = 0 and its ramp gain exactly 1, see filters_test.cpp).
StateSpace derivative_filter_model(double w_rad_s, double Ts, C2dMethod method) {
    require_positive("w_rad_s", w_rad_s);
    require_positive("Ts", Ts);
    const StateSpace h(Eigen::MatrixXd::Constant(1, 1, -w_rad_s), Eigen::MatrixXd::Constant(1, 1, 1.0),
                       Eigen::MatrixXd::Constant(1, 1, -w_rad_s * w_rad_s),
                       Eigen::MatrixXd::Constant(1, 1, w_rad_s));
    return c2d(h, Ts, method);
}

DerivativeFilter::DerivativeFilter(double w_rad_s, double Ts, C2dMethod method) : w_(w_rad_s), Ts_(Ts) {
    const StateSpace d = derivative_filter_model(w_rad_s, Ts, method);
    a_ = d.A(0, 0);
    b_ = d.B(0, 0);
    c_ = d.C(0, 0);
    d_ = d.D(0, 0);
    reset(0.0);
}

// The filter runs on the deviation e = y - y0 from the value it was reset on. H(1) = 0, so
// this changes the output only by rounding, but it makes "at rest on y0" exact (the next
// update(y0) returns exactly 0) and avoids the cancellation c z + d y of two large terms when
// y sits far from zero (an encoder count, an absolute angle).
void DerivativeFilter::reset(double y0) {
    if (!std::isfinite(y0)) throw NonFiniteError("y0", "y0 must be a finite number");
    y0_ = y0;
    z_ = 0.0;
}

double DerivativeFilter::update(double y) {
    if (!std::isfinite(y))
        throw NonFiniteError("y", "the sample y is NaN or infinite; the filter state is unchanged, "
                                  "feed finite samples (or reset)");
    const double e = y - y0_;
    const double v = c_ * z_ + d_ * e;
    z_ = a_ * z_ + b_ * e;
    return v;
}

}  // namespace fulcrum::core
