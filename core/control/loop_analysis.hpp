#pragma once
// What a state-feedback design does before it runs: the root locus with respect to a scale
// of the gain, the damping of the closed-loop poles, and the linear closed-loop response.
// Gains are for u = -K x (x the deviation from the operating point), inputs in volts.
//
// Root locus in a gain scale k >= 0: the poles of the loop with gain k K,
//   continuous: eig(A - k B K),   discrete: eig(A - k B K) in the z-plane.
//   k = 0 gives the open-loop poles, k = 1 the design's closed-loop poles.
//
// Damping (as MATLAB's damp): for a continuous pole s,
//   w_n = |s| [rad/s],   zeta = -Re(s) / |s|   (s = 0: w_n = 0, zeta = -1),
//   time constant tau = -1 / Re(s) [s] (inf when Re s = 0; negative: an unstable pole);
// for a discrete pole z at sample time Ts, the same of its s-plane equivalent
//   s = ln(z) / Ts   (principal logarithm; z = 0: w_n = inf, zeta = 1, tau = 0).
//
// Linear closed-loop preview (core/control/response.hpp, exact ZOH stepping):
//   initial:  x' = (A - B K) x from x(0) = x0 (or x[k+1] = (A - B K) x[k]),   u = -K x;
//   step:     a reference r on state `ref_state`, u = -K (x - r e_ref):
//             x' = (A - B K) x + B K e_ref r from x(0) = 0.
// Figures of the balanced state y = x[balanced]:
//   t_b: the first sample time with |y| <= band (core/metrics' balance_time, seed 000);
//   overshoot: how far y goes past zero, against where it started, in percent:
//              100 * max(0, max_t(-sign(y0) y(t))) / |y0| (undefined when y0 = 0);
//   peak |u| [V] and its time, against saturation_v [V] (the rig's limit; the linear loop
//   knows none, so a peak above it means the real loop saturates).
#include <Eigen/Dense>
#include <complex>
#include <optional>
#include <string>
#include <vector>

namespace fulcrum::core {

struct RootLocus {
    Eigen::VectorXd k;        // the gain scales, increasing from 0 to k_max, 1 among them
    Eigen::MatrixXcd poles;   // k.size() x n: row i the poles at k(i), each column one branch
    Eigen::Index design_index = 0;  // k(design_index) == 1
    // Where a branch crosses the stability boundary (imaginary axis / unit circle) between
    // two grid points, refined by bisection on k: the scale and the pole there.
    std::vector<std::pair<double, std::complex<double>>> boundary_crossings;
    double Ts = 0.0;
};

// The locus of eig(A - k B K) for k in [0, k_max]: `points` scales spread evenly, plus a
// geometric cluster about k = 1 (1 +- 10^-3 .. 1), so the design's neighbourhood is dense.
// Branches are followed by matching each pole to the nearest one of the previous scale.
// Throws DimensionError("K") for a K that is not m x n, ValueError("k_max") unless
// 1 <= k_max <= 1e6, ValueError("points") unless 10 <= points <= 10000.
RootLocus root_locus(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                     const Eigen::Ref<const Eigen::MatrixXd>& K, double Ts = 0.0, double k_max = 10.0, int points = 201);

struct PoleDamping {
    std::complex<double> pole;        // s (continuous) or z (discrete)
    double natural_frequency_rad_s;   // w_n
    double damping_ratio;             // zeta
    double time_constant_s;           // tau
};

// One entry per pole, in the order given. Ts = 0: continuous. ValueError("Ts") when Ts < 0.
std::vector<PoleDamping> damp(const Eigen::Ref<const Eigen::VectorXcd>& poles, double Ts = 0.0);

struct PreviewFigures {
    Eigen::Index balanced_state = 0;
    double band = 0.05;
    std::optional<double> balance_time_s;  // t_b; nullopt: never within the band
    std::string balance_time_reason;       // why undefined
    std::optional<double> overshoot_percent;
    std::string overshoot_reason;
    double peak_abs_u_v = 0.0;             // max over t and inputs of |u|
    double peak_u_time_s = 0.0;
    std::optional<double> saturation_v;    // the limit compared with
    bool exceeds_saturation = false;       // peak |u| > saturation_v
};

struct ClosedLoopPreview {
    Eigen::VectorXd t;    // N sample times [s]
    Eigen::MatrixXd x;    // N x n states (deviation from the operating point)
    Eigen::MatrixXd u;    // N x m inputs [V]
    PreviewFigures figures;
    double Ts = 0.0;
};

// Free response of the linear closed loop from x0 over [0, duration_s], sampled every dt_s
// (continuous; a discrete loop steps at its Ts and dt_s is ignored). Errors: DimensionError
// ("x0", "K"), ValueError("duration_s") unless 0 < duration_s <= 1e4, ValueError("dt_s"),
// ValueError("balanced_state") out of range, ValueError("band") unless > 0,
// ValueError("saturation_v") unless > 0 when given; at most 1e6 samples.
ClosedLoopPreview closed_loop_initial(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                                      const Eigen::Ref<const Eigen::MatrixXd>& K, const Eigen::Ref<const Eigen::VectorXd>& x0,
                                      double duration_s, double dt_s, double Ts = 0.0, Eigen::Index balanced_state = 0,
                                      double band = 0.05, std::optional<double> saturation_v = std::nullopt);

struct StepFigures {
    Eigen::Index ref_state = 0;
    double reference = 1.0;
    double final_value = 0.0;               // x_ref_state at the end of the preview
    double steady_state = 0.0;              // its limit, -((A - BK)^-1 B K e_ref r)[ref] (continuous)
    std::optional<double> overshoot_percent;  // 100 (max x_ref - x_ss) / |x_ss|, x_ss != 0
    std::optional<double> settling_time_s;  // last time outside +-2 % of x_ss, when it settles
    double peak_abs_u_v = 0.0;
    double peak_u_time_s = 0.0;
    std::optional<double> saturation_v;
    bool exceeds_saturation = false;
};

struct StepPreview {
    Eigen::VectorXd t;
    Eigen::MatrixXd x;
    Eigen::MatrixXd u;
    StepFigures figures;
    double Ts = 0.0;
};

// The response to a step r on the reference of state ref_state, from x = 0. Errors as
// closed_loop_initial, ValueError("ref_state") out of range, ValueError("reference") unless
// finite and nonzero.
StepPreview closed_loop_step(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                             const Eigen::Ref<const Eigen::MatrixXd>& K, double duration_s, double dt_s, double Ts = 0.0,
                             Eigen::Index ref_state = 0, double reference = 1.0,
                             std::optional<double> saturation_v = std::nullopt);

}  // namespace fulcrum::core
