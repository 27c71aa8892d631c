#pragma once
// Discretization of continuous LTI models at sample time Ts [s].
//   zoh:    Ad = e^(A Ts), Bd = int_0^Ts e^(A t) dt B, from the exponential of the augmented
//           matrix [[A, B], [0, 0]] Ts (Van Loan); C, D unchanged.
//   foh:    triangle hold (input linear between samples), from e^([[A, B, 0], [0, 0, I/Ts],
//           [0, 0, 0]] Ts); MATLAB's c2d 'foh' convention (C unchanged, D and B adjusted).
//   tustin: s = (2/Ts) (z - 1)/(z + 1); with prewarp w [rad/s] > 0, s = (w / tan(w Ts/2)) ...
//           so the response matches exactly at w.
//   d2c:    inverse of zoh by the matrix logarithm of [[Ad, Bd], [0, I]].
#include <string>

#include "core/control/state_space.hpp"

namespace fulcrum::core {

enum class C2dMethod { zoh, foh, tustin };

// "zoh", "foh", "tustin" (also "bilinear"); ValueError("method") otherwise.
C2dMethod parse_c2d_method(const std::string& name);
std::string to_string(C2dMethod method);

// Throws ValueError("Ts") unless Ts > 0, ValueError("model.Ts") when the model is already
// discrete, ValueError("prewarp_rad_s") when the prewarp frequency is negative, not finite or
// at or beyond Nyquist (w Ts / 2 >= pi / 2), or given for a method other than tustin.
// Tustin throws ValueError("Ts") (ValueError("prewarp_rad_s") when prewarping) when
// I - A/alpha is singular, i.e. A has an eigenvalue at alpha = 2/Ts (or w/tan(w Ts/2)).
// State coordinates: zoh keeps x; foh's state is xi[k] = x[k] - G2 u[k] (see discretize.cpp);
// tustin's is Franklin-Powell's (Bd = (2/alpha) (I - A/alpha)^-1 B, Cd = C (I - A/alpha)^-1).
StateSpace c2d(const StateSpace& model, double Ts, C2dMethod method = C2dMethod::zoh,
               double prewarp_rad_s = 0.0);

// ZOH inverse. Throws ValueError("model.Ts") for a continuous model and ValueError("model.A")
// when Ad has an eigenvalue on the closed negative real axis (no real logarithm).
StateSpace d2c(const StateSpace& model);

}  // namespace fulcrum::core
