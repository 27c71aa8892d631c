#pragma once
// The loop transfer of state feedback at the plant input, its Bode diagram and its stability
// margins.
//
// The loop u = -K x on dx/dt = A x + B u (or x[k+1] = A x[k] + B u[k]) broken at the plant
// input: a signal v injected where u enters comes back as -L v with
//   continuous: L(s) = K (sI - A)^-1 B,   s = j w            (w in rad/s)
//   discrete:   L(z) = K (zI - A)^-1 B,   z = e^(j w Ts),  0 < w <= pi / Ts (Nyquist)
// and the closed loop is stable when 1 + L has the zeros eig(A - B K) inside the stable region.
// Single input (m = 1): L is a scalar. With a = det(sI - A) and c = det(sI - A + B K),
//   1 + L = c / a,   so L = (c - a) / a
// (the matrix determinant lemma), which gives the polynomials the crossings are roots of.
//
// Margins as MATLAB's and GNU Octave's margin() define them for this loop (negative feedback):
//   phase crossover w_pc: L(j w_pc) real and negative (phase -180 deg mod 360), w_pc > 0;
//     gain margin g = 1 / |L(j w_pc)| (reported in dB, 20 log10 g): the loop gain may be scaled
//     by up to g before a pole reaches the stability boundary. Of several crossings, those with
//     -1 <= L < 0 (g >= 1) come first and the smallest g is taken; else (every crossing with
//     L < -1: an open-loop unstable plant, g < 1, the gain may not be reduced below g) the
//     largest g. No crossing: g = +inf, w_pc NaN.
//   gain crossover w_gc: |L(j w_gc)| = 1, w_gc > 0; phase margin
//     PM = 180 deg + arg L(j w_gc), wrapped to (-180, 180] deg; of several, the one smallest in
//     magnitude. No crossing: PM = +inf, w_gc NaN.
// Frequencies in rad/s, magnitudes in dB (20 log10 |L|), phases in degrees.
#include <Eigen/Dense>
#include <complex>
#include <vector>

namespace fulcrum::core {

// L(lambda) = K (lambda I - A)^-1 B (m x m), at one point lambda of the complex plane
// (s for a continuous loop, z for a discrete one). Throws DimensionError naming "A", "B" or
// "K" for shapes that do not fit (K is m x n), NonFiniteError, and ValueError("frequency")
// when lambda is an eigenvalue of A (L has a pole there).
Eigen::MatrixXcd loop_transfer(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                               const Eigen::Ref<const Eigen::MatrixXd>& K, std::complex<double> lambda);

// A logarithmic frequency grid [rad/s] covering the dynamics of A and A - B K: from a decade
// below the smallest nonzero pole magnitude to a decade above the largest (poles of a
// discrete loop taken as s = ln(z) / Ts), `per_decade` points a decade, ending at the Nyquist
// frequency pi / Ts for a discrete loop. Ts = 0: continuous. ValueError("per_decade") unless
// 2 <= per_decade <= 1000, ValueError("Ts") when Ts < 0.
Eigen::VectorXd loop_frequency_grid(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                                    const Eigen::Ref<const Eigen::MatrixXd>& K, double Ts = 0.0, int per_decade = 50);

struct Bode {
    Eigen::VectorXd w;             // rad/s, increasing
    Eigen::VectorXcd L;            // L(j w) or L(e^(j w Ts))
    Eigen::VectorXd magnitude_db;  // 20 log10 |L|
    Eigen::VectorXd phase_deg;     // arg L, unwrapped along w (no jumps over 180 deg), starting in (-180, 180]
    double Ts = 0.0;
};

// The single-input loop's frequency response at the frequencies w (each > 0, and <= pi / Ts
// when discrete). ValueError("K") when m != 1 (the margins are those of one loop), ValueError("w")
// for a bad frequency; a frequency at a pole of L (an imaginary-axis or unit-circle eigenvalue
// of A) gives an infinite magnitude there.
Bode loop_bode(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
               const Eigen::Ref<const Eigen::MatrixXd>& K, const Eigen::Ref<const Eigen::VectorXd>& w, double Ts = 0.0);

struct Crossing {
    double w = 0.0;                 // rad/s
    std::complex<double> L;         // the loop transfer there
};

struct Margins {
    double gain_margin = 0.0;         // g (a factor), +inf when there is no phase crossover
    double gain_margin_db = 0.0;      // 20 log10 g
    double phase_crossover_rad_s = 0.0;  // w_pc, NaN when none
    double phase_margin_deg = 0.0;    // PM, +inf when there is no gain crossover
    double gain_crossover_rad_s = 0.0;   // w_gc, NaN when none
    std::vector<Crossing> phase_crossings;  // every w > 0 with L real and negative, increasing w
    std::vector<Crossing> gain_crossings;   // every w > 0 with |L| = 1, increasing w
    bool closed_loop_stable = false;  // eig(A - B K) in the open left half plane / unit disk
    double Ts = 0.0;
};

// The margins of the single-input loop broken at the plant input (definitions above). The
// crossings are the real positive roots of Im(L) = 0 and |L|^2 = 1 as polynomials in w
// (continuous) or z on the unit circle (discrete), each polished on L itself.
// ValueError("K") when m != 1.
Margins loop_margins(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                     const Eigen::Ref<const Eigen::MatrixXd>& K, double Ts = 0.0);

}  // namespace fulcrum::core
