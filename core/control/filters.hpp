#pragma once
// Discrete high-pass derivative filter (seed 003, eq. 33): the continuous filter
//   H(s) = w s / (s + w)   [w: cut-off, rad/s; the output estimates dy/dt below w]
// discretized at Ts [s]. Quanser's recommended w is 50 rad/s. State space of H:
//   dz/dt = -w z + y,   v = -w^2 z + w y.
#include <Eigen/Dense>

#include "core/control/discretize.hpp"
#include "core/control/state_space.hpp"

namespace fulcrum::core {

// Discrete state-space model (1 state, 1 input, 1 output) of w s / (s + w) at Ts.
// Throws ValueError("w_rad_s") unless w > 0 and finite, ValueError("Ts") unless Ts > 0.
// With Tustin (the default) the discrete gain at w0 equals |H(j wa)| at the warped
// wa = (2/Ts) tan(w0 Ts/2); a ramp y = a t gives v -> a exactly after the transient.
StateSpace derivative_filter_model(double w_rad_s, double Ts, C2dMethod method = C2dMethod::tustin);

// Runs the filter on one signal sample by sample. Throws ValueError for w <= 0 or Ts <= 0.
class DerivativeFilter {
public:
    DerivativeFilter(double w_rad_s, double Ts, C2dMethod method = C2dMethod::tustin);
    // Start at rest on the constant signal y0 (output 0; the next update(y0) returns 0).
    // Construction leaves the filter at rest on 0. NonFiniteError("y0") for NaN/inf.
    void reset(double y0 = 0.0);
    // Feeds sample y[k], returns the derivative estimate v[k] [units of y per second].
    // NonFiniteError("y") for NaN/inf (the state is left unchanged).
    double update(double y);
    double cutoff_rad_s() const { return w_; }
    double sample_time_s() const { return Ts_; }

private:
    double w_, Ts_;
    double a_, b_, c_, d_;  // discrete scalar state space
    double z_ = 0.0;   // state, relative to rest on y0_
    double y0_ = 0.0;  // signal value of the last reset; the filter runs on y - y0_
};

}  // namespace fulcrum::core
