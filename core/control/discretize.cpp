#include "core/control/discretize.hpp"

#include <cmath>
#include <complex>
#include <sstream>
#include <unsupported/Eigen/MatrixFunctions>

#include "core/control/checks.hpp"
#include "core/control/errors.hpp"

namespace fulcrum::core {

namespace {

constexpr double kPi = 3.14159265358979323846;

// A StateSpace is a plain struct whose members can be assigned after construction, so the
// shapes are checked again here, naming the member as "model.X".
void check_model(const StateSpace& model) {
    require_square("model.A", model.A);
    require_finite("model.A", model.A);
    const Eigen::Index n = model.A.rows();
    if (model.B.rows() != n || model.B.cols() == 0)
        throw DimensionError("model.B", "model.B is " + shape_string(model.B) + " but must have " +
                                            std::to_string(n) + " rows (model.A is " +
                                            shape_string(model.A) + ") and at least one column");
    require_finite("model.B", model.B);
    if (model.C.cols() != n || model.C.rows() == 0)
        throw DimensionError("model.C", "model.C is " + shape_string(model.C) + " but must have " +
                                            std::to_string(n) + " columns and at least one row");
    require_finite("model.C", model.C);
    require_shape("model.D", model.D, model.C.rows(), model.B.cols());
    require_finite("model.D", model.D);
    if (!std::isfinite(model.Ts) || model.Ts < 0.0)
        throw ValueError("model.Ts", "model.Ts must be 0 (continuous) or a sample time > 0 in seconds");
}

// Zero-order hold. With u constant over a step, [x; u]' = [[A, B], [0, 0]] [x; u], so
//   exp([[A, B], [0, 0]] Ts) = [[Ad, Bd], [0, I]],  Ad = e^(A Ts),  Bd = int_0^Ts e^(A s) ds B.
// Van Loan (1978), "Computing integrals involving the matrix exponential", IEEE TAC 23(3),
// Theorem 1: the integral comes out of one exponential of the block-triangular matrix, which
// stays accurate when A is singular (no A^-1 (e^(A Ts) - I) B formula is needed). Eigen's
// MatrixExponential is Higham's scaling and squaring with a [13/13] Pade approximant.
StateSpace c2d_zoh(const StateSpace& sys, double Ts) {
    const Eigen::Index n = sys.n(), m = sys.m();
    Eigen::MatrixXd M = Eigen::MatrixXd::Zero(n + m, n + m);
    M.topLeftCorner(n, n) = sys.A * Ts;
    M.topRightCorner(n, m) = sys.B * Ts;
    const Eigen::MatrixXd E = M.exp();
    StateSpace d;
    d.A = E.topLeftCorner(n, n);
    d.B = E.topRightCorner(n, m);
    d.C = sys.C;
    d.D = sys.D;
    d.Ts = Ts;
    return d;
}

// First-order (triangle) hold: u is linear between samples, u(kT + s) = u[k] + (u[k+1] - u[k]) s/T.
// Franklin, Powell & Workman, "Digital Control of Dynamic Systems", 3rd ed., sec. 6.3.2
// (triangle-hold equivalent); the integrals again from one exponential (Van Loan 1978):
//   exp([[A, B, 0], [0, 0, I/T], [0, 0, 0]] T) = [[Phi, G1, G2], [0, I, I], [0, 0, I]]
//   Phi = e^(A T),  G1 = int_0^T e^(A s) ds B,  G2 = int_0^T e^(A (T - s)) B s/T ds
// (block (1,3) F(t) obeys F' = A F + B t/T, F(0) = 0). Integrating over one step,
//   x[k+1] = Phi x[k] + (G1 - G2) u[k] + G2 u[k+1],
// which needs u[k+1]. The state change xi[k] = x[k] - G2 u[k] makes it causal:
//   xi[k+1] = Phi xi[k] + (G1 + (Phi - I) G2) u[k],   y[k] = C xi[k] + (D + C G2) u[k].
// So Ad = Phi, Bd = G1 + (Phi - I) G2, Cd = C, Dd = D + C G2: MATLAB's c2d 'foh' convention
// (with G2' = T G2 from [[A, B, 0], [0, 0, I], [0, 0, 0]] T: Bd = G1 + Phi G2'/T - G2'/T).
StateSpace c2d_foh(const StateSpace& sys, double Ts) {
    const Eigen::Index n = sys.n(), m = sys.m();
    Eigen::MatrixXd M = Eigen::MatrixXd::Zero(n + 2 * m, n + 2 * m);
    M.topLeftCorner(n, n) = sys.A * Ts;
    M.block(0, n, n, m) = sys.B * Ts;
    M.block(n, n + m, m, m) = Eigen::MatrixXd::Identity(m, m);  // (I/T) * T
    const Eigen::MatrixXd E = M.exp();
    const Eigen::MatrixXd Phi = E.topLeftCorner(n, n);
    const Eigen::MatrixXd G1 = E.block(0, n, n, m);
    const Eigen::MatrixXd G2 = E.block(0, n + m, n, m);
    StateSpace d;
    d.A = Phi;
    d.B = G1 + (Phi - Eigen::MatrixXd::Identity(n, n)) * G2;
    d.C = sys.C;
    d.D = sys.D + sys.C * G2;
    d.Ts = Ts;
    return d;
}

// Bilinear transform s = alpha (z - 1)/(z + 1), alpha = 2/T, or w/tan(w T/2) with prewarp w
// so that z = e^(j w T) maps to s = j w exactly (Franklin, Powell & Workman sec. 6.3.1).
// With E = I - A/alpha, substituting into C (sI - A)^-1 B + D gives
//   (sI - A)^-1 = (z + 1) (zI - Ad)^-1 E^-1 / alpha,   Ad = E^-1 (I + A/alpha) = 2 E^-1 - I,
// and since I + Ad = 2 E^-1, (z + 1)(zI - Ad)^-1 = I + 2 E^-1 (zI - Ad)^-1. A realization is
//   Ad = 2 E^-1 - I,  Bd = (2/alpha) E^-1 B,  Cd = C E^-1,  Dd = D + C E^-1 B / alpha,
// the form of Franklin, Powell & Workman (Bd = T E^-1 B for alpha = 2/T): the state keeps the
// continuous state's scale (Ad ~ I + A T, Bd ~ B T, Cd ~ C for small T). MATLAB balances the
// factor sqrt(2/alpha) between Bd and Cd instead; the transfer function is the same.
// Writing Ad as 2 E^-1 - I reuses the one LU of E instead of forming (I + A/alpha) E^-1.
StateSpace c2d_tustin(const StateSpace& sys, double Ts, double prewarp) {
    const Eigen::Index n = sys.n();
    const double alpha = prewarp > 0.0 ? prewarp / std::tan(prewarp * Ts / 2.0) : 2.0 / Ts;
    const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(n, n);
    const Eigen::MatrixXd E = I - sys.A / alpha;
    const Eigen::PartialPivLU<Eigen::MatrixXd> lu(E);
    const double rcond = lu.rcond();
    if (!(rcond > 1e-13)) {
        // Name the eigenvalue of A closest to alpha: that is what makes E singular.
        const Eigen::VectorXcd ev = sys.A.eigenvalues();
        std::complex<double> nearest = ev(0);
        for (Eigen::Index i = 1; i < ev.size(); ++i)
            if (std::abs(ev(i) - alpha) < std::abs(nearest - alpha)) nearest = ev(i);
        const std::string field = prewarp > 0.0 ? "prewarp_rad_s" : "Ts";
        throw ValueError(field, "Tustin needs I - A/alpha invertible, but A has the eigenvalue " +
                                    format_complex(nearest.real(), nearest.imag()) +
                                    " at (or numerically at) alpha = " +
                                    (prewarp > 0.0 ? "w/tan(w Ts/2)" : std::string("2/Ts")) + " = " +
                                    format_number(alpha) + " rad/s (reciprocal condition " + format_number(rcond) +
                                    "); choose a different " +
                                    (prewarp > 0.0 ? "Ts or prewarp frequency" : std::string("Ts")) +
                                    " or another method");
    }
    const Eigen::MatrixXd Einv = lu.inverse();
    StateSpace d;
    d.A = 2.0 * Einv - I;
    d.B = (2.0 / alpha) * (Einv * sys.B);
    d.C = sys.C * Einv;
    d.D = sys.D + (sys.C * (Einv * sys.B)) / alpha;
    d.Ts = Ts;
    return d;
}

}  // namespace

C2dMethod parse_c2d_method(const std::string& name) {
    if (name == "zoh") return C2dMethod::zoh;
    if (name == "foh") return C2dMethod::foh;
    if (name == "tustin" || name == "bilinear") return C2dMethod::tustin;
    throw ValueError("method", "unknown discretization method \"" + name +
                                   "\"; use \"zoh\", \"foh\" or \"tustin\" (also \"bilinear\")");
}

std::string to_string(C2dMethod method) {
    switch (method) {
        case C2dMethod::zoh: return "zoh";
        case C2dMethod::foh: return "foh";
        case C2dMethod::tustin: return "tustin";
    }
    return "unknown";
}

StateSpace c2d(const StateSpace& model, double Ts, C2dMethod method, double prewarp_rad_s) {
    require_positive("Ts", Ts);
    check_model(model);
    if (model.is_discrete())
        throw ValueError("model.Ts", "the model is already discrete (model.Ts = " + format_number(model.Ts) +
                                         " s); c2d needs a continuous model (Ts = 0); use d2c first "
                                         "to resample it");
    if (!std::isfinite(prewarp_rad_s) || prewarp_rad_s < 0.0)
        throw ValueError("prewarp_rad_s", "prewarp_rad_s must be 0 (no prewarp) or a finite frequency "
                                          "> 0 in rad/s, got " + format_number(prewarp_rad_s));
    if (prewarp_rad_s > 0.0) {
        if (method != C2dMethod::tustin)
            throw ValueError("prewarp_rad_s", "a prewarp frequency only applies to the tustin method, "
                                              "not " + to_string(method) + "; pass 0 or use tustin");
        // tan(w Ts/2) has its pole at w = pi/Ts, the Nyquist frequency.
        if (prewarp_rad_s * Ts / 2.0 >= kPi / 2.0)
            throw ValueError("prewarp_rad_s", "prewarp_rad_s = " + format_number(prewarp_rad_s) +
                                                  " rad/s is at or beyond the Nyquist frequency pi/Ts = " +
                                                  format_number(kPi / Ts) + " rad/s; choose a lower frequency or a "
                                                  "smaller Ts");
    }
    switch (method) {
        case C2dMethod::zoh: return c2d_zoh(model, Ts);
        case C2dMethod::foh: return c2d_foh(model, Ts);
        case C2dMethod::tustin: return c2d_tustin(model, Ts, prewarp_rad_s);
    }
    throw ValueError("method", "unknown discretization method");
}

// Inverse of the ZOH map: the exponential relation of c2d_zoh read backwards,
//   log([[Ad, Bd], [0, I]]) = [[A, B], [0, 0]] Ts.
// A real logarithm (the principal one) exists when the augmented matrix has no eigenvalue on
// the closed negative real axis (Higham, "Functions of Matrices", Thm. 1.31); its eigenvalues
// are Ad's plus 1s. Eigen computes it by Schur-Parlett with inverse scaling and squaring.
StateSpace d2c(const StateSpace& model) {
    check_model(model);
    if (!model.is_discrete())
        throw ValueError("model.Ts", "the model is continuous (model.Ts = 0); d2c needs a discrete "
                                     "model with its sample time Ts > 0");
    const Eigen::Index n = model.n(), m = model.m();
    const Eigen::VectorXcd ev = model.A.eigenvalues();
    const double scale = std::max(1.0, model.A.norm());
    for (Eigen::Index i = 0; i < ev.size(); ++i) {
        const std::complex<double> l = ev(i);
        const bool on_axis = l.real() <= 0.0 && std::abs(l.imag()) <= 1e-10 * std::max(std::abs(l), 1e-300);
        if (on_axis || std::abs(l) <= 1e-14 * scale)
            throw ValueError("model.A",
                             "model.A has the eigenvalue " + format_complex(l.real(), l.imag()) +
                                 " on the closed negative real axis, so it has no real matrix "
                                 "logarithm and is not the ZOH discretization of a real continuous "
                                 "model at this Ts; no d2c exists (a model sampled faster, with a "
                                 "smaller Ts, avoids this)");
    }
    Eigen::MatrixXd M = Eigen::MatrixXd::Identity(n + m, n + m);
    M.topLeftCorner(n, n) = model.A;
    M.topRightCorner(n, m) = model.B;
    const Eigen::MatrixXd L = M.log();
    if (!L.allFinite())
        throw ValueError("model.A", "the matrix logarithm of [[A, B], [0, I]] failed (non-finite "
                                    "result); model.A is too close to singular for d2c");
    StateSpace c;
    c.A = L.topLeftCorner(n, n) / model.Ts;
    c.B = L.topRightCorner(n, m) / model.Ts;
    c.C = model.C;
    c.D = model.D;
    c.Ts = 0.0;
    return c;
}

}  // namespace fulcrum::core
