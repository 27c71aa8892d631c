#include "core/control/frequency.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/constants.hpp"
#include "core/control/analysis.hpp"
#include "core/control/checks.hpp"
#include "core/control/errors.hpp"
#include "core/control/state_space.hpp"

namespace fulcrum::core {

namespace {

using cd = std::complex<double>;
using Poly = std::vector<cd>;  // ascending powers
constexpr double kFreqInf = std::numeric_limits<double>::infinity();
constexpr double kFreqNaN = std::numeric_limits<double>::quiet_NaN();

void check_single_input(const Eigen::Ref<const Eigen::MatrixXd>& B) {
    if (B.cols() != 1)
        throw ValueError("K", "the loop transfer, Bode diagram and margins are for one input (m = 1); this loop has m = " +
                                  std::to_string(B.cols()) + " inputs: break it at one input at a time");
}

void check_freq_ts(double Ts) {
    if (!(Ts >= 0.0) || !std::isfinite(Ts))
        throw ValueError("Ts", "Ts must be 0 (continuous) or a sample time > 0 s, got " + format_number(Ts));
}

// Monic polynomial with the given roots (ascending powers).
Poly poly_from_roots(const Eigen::VectorXcd& r) {
    Poly p{cd(1.0)};
    for (Eigen::Index i = 0; i < r.size(); ++i) {
        Poly q(p.size() + 1, cd(0.0));
        for (std::size_t k = 0; k < p.size(); ++k) {
            q[k + 1] += p[k];
            q[k] -= r(i) * p[k];
        }
        p = std::move(q);
    }
    return p;
}

Poly conv(const Poly& a, const Poly& b) {
    Poly c(a.size() + b.size() - 1, cd(0.0));
    for (std::size_t i = 0; i < a.size(); ++i)
        for (std::size_t k = 0; k < b.size(); ++k) c[i + k] += a[i] * b[k];
    return c;
}

Poly padded(Poly p, std::size_t size) {
    p.resize(std::max(size, p.size()), cd(0.0));
    return p;
}

Poly reversed(Poly p) {
    std::reverse(p.begin(), p.end());
    return p;
}

Poly conj_coeffs(Poly p) {
    for (auto& c : p) c = std::conj(c);
    return p;
}

// p(j w) as a polynomial in w: coefficient k times j^k.
Poly on_imaginary_axis(Poly p) {
    cd jk(1.0);
    for (auto& c : p) {
        c *= jk;
        jk *= cd(0.0, 1.0);
    }
    return p;
}

// Roots of the real polynomial c (ascending powers) from its companion matrix, after
// dropping negligible leading coefficients and scaling the variable to the roots' size.
Eigen::VectorXcd real_poly_roots(std::vector<double> c) {
    double big = 0.0;
    for (double v : c) big = std::max(big, std::abs(v));
    if (big == 0.0) return {};
    while (!c.empty() && std::abs(c.back()) <= 1e-13 * big) c.pop_back();
    std::size_t zeros = 0;  // exact roots at 0
    while (zeros + 1 < c.size() && c[zeros] == 0.0) ++zeros;
    c.erase(c.begin(), c.begin() + static_cast<std::ptrdiff_t>(zeros));
    const Eigen::Index d = static_cast<Eigen::Index>(c.size()) - 1;
    Eigen::VectorXcd out(d + static_cast<Eigen::Index>(zeros));
    out.setZero();
    if (d <= 0) return out;
    // Scale x = sigma y so that the coefficients of y are balanced (largest root about 1).
    double sigma = 0.0;
    for (Eigen::Index k = 0; k < d; ++k)
        sigma = std::max(sigma, std::pow(std::abs(c[k] / c[d]), 1.0 / static_cast<double>(d - k)));
    if (!(sigma > 0.0) || !std::isfinite(sigma)) sigma = 1.0;
    Eigen::MatrixXd M = Eigen::MatrixXd::Zero(d, d);
    for (Eigen::Index k = 0; k < d; ++k) M(0, k) = -c[d - 1 - k] / c[d] / std::pow(sigma, static_cast<double>(k + 1));
    for (Eigen::Index k = 1; k < d; ++k) M(k, k - 1) = 1.0;
    Eigen::EigenSolver<Eigen::MatrixXd> es(M, false);
    out.head(d) = es.eigenvalues() * sigma;
    return out;
}

std::vector<double> real_part(const Poly& p) {
    std::vector<double> r(p.size());
    for (std::size_t k = 0; k < p.size(); ++k) r[k] = p[k].real();
    return r;
}

std::vector<double> imag_part(const Poly& p) {
    std::vector<double> r(p.size());
    for (std::size_t k = 0; k < p.size(); ++k) r[k] = p[k].imag();
    return r;
}

cd loop_scalar(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, const Eigen::MatrixXd& K, cd lambda) {
    const Eigen::Index n = A.rows();
    Eigen::MatrixXcd M = -A.cast<cd>();
    M.diagonal().array() += lambda;
    const Eigen::PartialPivLU<Eigen::MatrixXcd> lu(M);
    const Eigen::VectorXcd x = lu.solve(B.cast<cd>());
    (void)n;
    return (K.cast<cd>() * x)(0, 0);
}

cd lambda_at(double w, double Ts) { return Ts > 0.0 ? std::exp(cd(0.0, w * Ts)) : cd(0.0, w); }

// Secant polishing of a root w0 > 0 of f, kept only when it stays close.
template <class F>
double polish(F&& f, double w0, double w_max) {
    double a = w0, b = w0 * (1.0 + 1e-7);
    double fa = f(a), fb = f(b);
    for (int it = 0; it < 20 && std::isfinite(fa) && std::isfinite(fb) && fb != fa; ++it) {
        const double c = b - fb * (b - a) / (fb - fa);
        if (!(c > 0.0) || c > w_max || std::abs(c - w0) > 1e-3 * w0) return w0;
        a = b;
        fa = fb;
        b = c;
        fb = f(b);
        if (std::abs(b - a) <= 1e-15 * b) break;
    }
    return (std::isfinite(b) && b > 0.0) ? b : w0;
}

// Positive frequencies from the roots of the crossing polynomial: continuous, the real
// positive roots w; discrete, the roots z on the unit circle as w = arg(z) / Ts in (0, pi/Ts].
std::vector<double> frequencies_from_roots(const Eigen::VectorXcd& roots, double Ts) {
    std::vector<double> w;
    for (Eigen::Index i = 0; i < roots.size(); ++i) {
        const cd r = roots(i);
        if (Ts > 0.0) {
            if (std::abs(std::abs(r) - 1.0) < 1e-6 && std::arg(r) > 1e-12) w.push_back(std::arg(r) / Ts);
        } else if (std::abs(r.imag()) < 1e-6 * std::max(1.0, std::abs(r)) && r.real() > 0.0) {
            w.push_back(r.real());
        }
    }
    return w;
}

// The crossings found on the grid, then those from the polynomial roots that the grid did not
// find (a tangent touch, or one outside the grid), in increasing w.
std::vector<Crossing> merged(const std::vector<Crossing>& found, const std::vector<Crossing>& roots) {
    std::vector<Crossing> scan;
    for (const auto& x : found) {
        bool known = false;
        for (const auto& y : scan) known = known || std::abs(x.w - y.w) <= 1e-6 * x.w;
        if (!known) scan.push_back(x);
    }
    for (const auto& x : roots) {
        bool known = false;
        for (const auto& y : scan) known = known || std::abs(x.w - y.w) <= 1e-6 * x.w;
        if (!known) scan.push_back(x);
    }
    std::sort(scan.begin(), scan.end(), [](const Crossing& a, const Crossing& b) { return a.w < b.w; });
    return scan;
}

// Sign changes of f between neighbouring grid frequencies, each bisected to the root.
template <class F>
std::vector<double> scan_roots(F&& f, const Eigen::VectorXd& w) {
    std::vector<double> out;
    double w0 = w(0), f0 = f(w0);
    for (Eigen::Index i = 1; i < w.size(); ++i) {
        const double w1 = w(i), f1 = f(w1);
        if (std::isfinite(f0) && std::isfinite(f1) && ((f0 < 0.0 && f1 > 0.0) || (f0 > 0.0 && f1 < 0.0))) {
            double lo = w0, hi = w1, flo = f0;
            for (int it = 0; it < 100 && hi - lo > 1e-15 * hi; ++it) {
                const double mid = 0.5 * (lo + hi), fm = f(mid);
                if ((fm < 0.0) == (flo < 0.0)) {
                    lo = mid;
                    flo = fm;
                } else {
                    hi = mid;
                }
            }
            out.push_back(0.5 * (lo + hi));
        }
        w0 = w1;
        f0 = f1;
    }
    return out;
}

}  // namespace

Eigen::MatrixXcd loop_transfer(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                               const Eigen::Ref<const Eigen::MatrixXd>& K, std::complex<double> lambda) {
    check_abk(A, B, K);
    if (!std::isfinite(lambda.real()) || !std::isfinite(lambda.imag()))
        throw NonFiniteError("frequency", "the point where L is evaluated must be finite");
    Eigen::MatrixXcd M = -A.cast<cd>();
    M.diagonal().array() += lambda;
    const Eigen::FullPivLU<Eigen::MatrixXcd> lu(M);
    if (!lu.isInvertible())
        throw ValueError("frequency", "L has a pole at " + format_complex(lambda.real(), lambda.imag()) +
                                          ": it is an eigenvalue of A; evaluate L beside it");
    return K.cast<cd>() * lu.solve(B.cast<cd>());
}

Eigen::VectorXd loop_frequency_grid(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                                    const Eigen::Ref<const Eigen::MatrixXd>& K, double Ts, int per_decade) {
    check_abk(A, B, K);
    check_freq_ts(Ts);
    if (per_decade < 2 || per_decade > 1000)
        throw ValueError("per_decade", "per_decade must be 2 .. 1000 points a decade, got " + std::to_string(per_decade));
    const Eigen::MatrixXd Acl = A - B * K;
    double lo = kFreqInf, hi = 0.0;
    for (const Eigen::VectorXcd& ev : {poles(A), poles(Acl)}) {
        for (Eigen::Index i = 0; i < ev.size(); ++i) {
            cd s = ev(i);
            if (Ts > 0.0) {
                if (std::abs(s) == 0.0) continue;  // a deadbeat pole: s = -inf
                s = std::log(s) / Ts;
            }
            const double r = std::abs(s);
            if (r > 1e-12 && std::isfinite(r)) {
                lo = std::min(lo, r);
                hi = std::max(hi, r);
            }
        }
    }
    if (!std::isfinite(lo)) lo = hi = 1.0;  // every pole at 0
    // A decade either side; a pole on a decade (|s| = 1 found as 0.99999) does not widen the grid.
    double e_lo = std::floor(std::log10(lo) + 1e-3) - 1.0, e_hi = std::ceil(std::log10(hi) - 1e-3) + 1.0;
    if (Ts > 0.0) e_hi = std::min(e_hi, std::log10(kPi / Ts));
    if (e_lo >= e_hi) e_lo = e_hi - 2.0;
    const auto count = static_cast<Eigen::Index>(std::ceil((e_hi - e_lo) * per_decade)) + 1;
    Eigen::VectorXd w(count);
    for (Eigen::Index i = 0; i < count; ++i)
        w(i) = std::pow(10.0, e_lo + (e_hi - e_lo) * static_cast<double>(i) / static_cast<double>(count - 1));
    if (Ts > 0.0) w(count - 1) = kPi / Ts;
    return w;
}

Bode loop_bode(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
               const Eigen::Ref<const Eigen::MatrixXd>& K, const Eigen::Ref<const Eigen::VectorXd>& w, double Ts) {
    check_abk(A, B, K);
    check_single_input(B);
    check_freq_ts(Ts);
    for (Eigen::Index i = 0; i < w.size(); ++i) {
        if (!(w(i) > 0.0) || !std::isfinite(w(i)))
            throw ValueError("w", "w[" + std::to_string(i) + "] must be a frequency > 0 rad/s, got " + format_number(w(i)));
        if (Ts > 0.0 && w(i) > kPi / Ts * (1.0 + 1e-12))
            throw ValueError("w", "w[" + std::to_string(i) + "] = " + format_number(w(i)) +
                                      " rad/s is above the Nyquist frequency pi / Ts = " + format_number(kPi / Ts) +
                                      " rad/s of this discrete loop");
    }
    Bode b;
    b.Ts = Ts;
    b.w = w;
    const Eigen::Index N = w.size();
    b.L.resize(N);
    b.magnitude_db.resize(N);
    b.phase_deg.resize(N);
    const Eigen::MatrixXd Ad = A, Bd = B, Kd = K;
    double prev = 0.0;
    for (Eigen::Index i = 0; i < N; ++i) {
        const cd L = loop_scalar(Ad, Bd, Kd, lambda_at(w(i), Ts));
        b.L(i) = L;
        b.magnitude_db(i) = 20.0 * std::log10(std::abs(L));
        double ph = std::arg(L) * 180.0 / kPi;
        if (i > 0 && std::isfinite(ph) && std::isfinite(prev)) ph += 360.0 * std::round((prev - ph) / 360.0);
        b.phase_deg(i) = ph;
        prev = ph;
    }
    return b;
}

Margins loop_margins(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                     const Eigen::Ref<const Eigen::MatrixXd>& K, double Ts) {
    check_abk(A, B, K);
    check_single_input(B);
    check_freq_ts(Ts);
    const Eigen::MatrixXd Ad = A, Bd = B, Kd = K;
    const Eigen::Index n = A.rows();
    const bool discrete = Ts > 0.0;
    const double w_max = discrete ? kPi / Ts : kFreqInf;
    // a = det(lambda I - A), c = det(lambda I - A + B K); L = N / D with N = c - a, D = a.
    const Poly D = poly_from_roots(poles(Ad));
    const Poly C = poly_from_roots(poles(Ad - Bd * Kd));
    Poly N(D.size(), cd(0.0));
    for (std::size_t k = 0; k < D.size(); ++k) N[k] = cd((C[k] - D[k]).real(), 0.0);
    Poly Dr(D.size()), Nr(D.size());
    for (std::size_t k = 0; k < D.size(); ++k) Dr[k] = cd(D[k].real(), 0.0);

    Eigen::VectorXcd gm_roots, pm_roots;
    if (!discrete) {
        const Poly Nj = on_imaginary_axis(N), Dj = on_imaginary_axis(Dr);
        gm_roots = real_poly_roots(imag_part(conv(Nj, conj_coeffs(Dj))));  // Im(N conj D) = 0
        const Poly nn = conv(Nj, conj_coeffs(Nj)), dd = conv(Dj, conj_coeffs(Dj));
        Poly diff = padded(nn, dd.size());
        for (std::size_t k = 0; k < dd.size(); ++k) diff[k] -= dd[k];
        pm_roots = real_poly_roots(real_part(diff));  // |N|^2 - |D|^2 = 0
    } else {
        // On |z| = 1, conj p(z) = p(1/z); times z^n: p_rev(z) = z^n p(1/z) (coefficients reversed).
        const std::size_t size = static_cast<std::size_t>(n) + 1;
        const Poly Np = padded(N, size), Dp = padded(Dr, size);
        const Poly Nrev = reversed(Np), Drev = reversed(Dp);
        Poly g = conv(Np, Drev), g2 = conv(Nrev, Dp);
        for (std::size_t k = 0; k < g.size(); ++k) g[k] -= g2[k];  // N(z) D(1/z) - N(1/z) D(z)
        gm_roots = real_poly_roots(real_part(g));
        Poly p = conv(Np, Nrev), p2 = conv(Dp, Drev);
        for (std::size_t k = 0; k < p.size(); ++k) p[k] -= p2[k];  // |N|^2 - |D|^2
        pm_roots = real_poly_roots(real_part(p));
    }

    auto L_at = [&](double w) { return loop_scalar(Ad, Bd, Kd, lambda_at(w, Ts)); };
    auto im_rel = [&](double x) { const cd L = L_at(x); return L.imag() / std::abs(L); };
    auto log_mag = [&](double x) { return std::log(std::abs(L_at(x))); };
    auto phase_crossing = [&](double w, std::vector<Crossing>& into) {
        const cd L = L_at(w);
        if (std::isfinite(std::abs(L)) && L.real() < 0.0 && std::abs(L.imag()) <= 1e-6 * std::abs(L)) into.push_back({w, L});
    };
    auto gain_crossing = [&](double w, std::vector<Crossing>& into) {
        const cd L = L_at(w);
        if (std::abs(std::abs(L) - 1.0) <= 1e-6) into.push_back({w, L});
    };
    Margins mg;
    mg.Ts = Ts;
    // The polynomial roots find every crossing of a well-conditioned loop; a discrete loop
    // sampled fast has its roots bunched near z = 1, where they lose their digits (Octave's
    // margin then misses them), so a dense grid (200 a decade, bisected on L) finds them too.
    std::vector<Crossing> pc, gc, pc_scan, gc_scan;
    for (double w : frequencies_from_roots(gm_roots, Ts)) phase_crossing(polish(im_rel, w, w_max), pc);
    for (double w : frequencies_from_roots(pm_roots, Ts)) gain_crossing(polish(log_mag, w, w_max), gc);
    const Eigen::VectorXd grid = loop_frequency_grid(Ad, Bd, Kd, Ts, 200);
    for (double w : scan_roots(im_rel, grid)) phase_crossing(w, pc_scan);
    for (double w : scan_roots(log_mag, grid)) gain_crossing(w, gc_scan);
    if (discrete) phase_crossing(w_max, pc_scan);  // z = -1: L is real there
    mg.phase_crossings = merged(pc_scan, pc);
    mg.gain_crossings = merged(gc_scan, gc);

    // Gain margin: crossings with -1 <= L < 0 first (smallest g >= 1), else the largest g < 1.
    mg.gain_margin = kFreqInf;
    mg.phase_crossover_rad_s = kFreqNaN;
    bool inner = false;
    for (const auto& x : mg.phase_crossings) {
        const double g = 1.0 / std::abs(x.L);
        const bool in = x.L.real() >= -1.0;
        if (in && (!inner || g < mg.gain_margin)) {
            inner = true;
            mg.gain_margin = g;
            mg.phase_crossover_rad_s = x.w;
        } else if (!in && !inner && (std::isnan(mg.phase_crossover_rad_s) || g > mg.gain_margin)) {
            mg.gain_margin = g;
            mg.phase_crossover_rad_s = x.w;
        }
    }
    mg.gain_margin_db = 20.0 * std::log10(mg.gain_margin);
    // Phase margin: 180 + arg L wrapped to (-180, 180], the one smallest in magnitude.
    mg.phase_margin_deg = kFreqInf;
    mg.gain_crossover_rad_s = kFreqNaN;
    for (const auto& x : mg.gain_crossings) {
        double pm = 180.0 + std::arg(x.L) * 180.0 / kPi;
        if (pm > 180.0) pm -= 360.0;
        if (std::abs(pm) < std::abs(mg.phase_margin_deg)) {
            mg.phase_margin_deg = pm;
            mg.gain_crossover_rad_s = x.w;
        }
    }
    const Eigen::VectorXcd cl = poles(Ad - Bd * Kd);
    mg.closed_loop_stable = true;
    for (Eigen::Index i = 0; i < cl.size(); ++i)
        if (!is_stable_pole(cl(i), discrete)) mg.closed_loop_stable = false;
    return mg;
}

}  // namespace fulcrum::core
