#include "core/control/loop_analysis.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/control/analysis.hpp"
#include "core/control/checks.hpp"
#include "core/control/errors.hpp"
#include "core/control/response.hpp"
#include "core/control/state_space.hpp"

namespace fulcrum::core {

namespace {

using cd = std::complex<double>;
constexpr double kLocusInf = std::numeric_limits<double>::infinity();

void check_locus_ts(double Ts) {
    if (!(Ts >= 0.0) || !std::isfinite(Ts))
        throw ValueError("Ts", "Ts must be 0 (continuous) or a sample time > 0 s, got " + format_number(Ts));
}

void check_state_index(Eigen::Index i, Eigen::Index n, const std::string& field) {
    if (i < 0 || i >= n)
        throw ValueError(field, field + " must be a state index 0 .. " + std::to_string(n - 1) + ", got " +
                                    std::to_string(i));
}

void check_timing(double duration_s, double dt_s, double Ts) {
    if (!(duration_s > 0.0) || duration_s > 1e4)
        throw ValueError("duration_s", "duration_s must be a time in (0, 1e4] s, got " + format_number(duration_s));
    const double step = Ts > 0.0 ? Ts : dt_s;
    if (Ts == 0.0 && (!(dt_s > 0.0) || !std::isfinite(dt_s)))
        throw ValueError("dt_s", "dt_s must be a step > 0 s, got " + format_number(dt_s));
    if (duration_s / step > 1e6)
        throw ValueError(Ts > 0.0 ? "duration_s" : "dt_s",
                         "duration_s / step = " + format_number(duration_s / step) +
                             " samples; at most 1e6: use a shorter duration or a longer step");
}

std::optional<double> checked_saturation(std::optional<double> s) {
    if (s && (!(*s > 0.0) || !std::isfinite(*s)))
        throw ValueError("saturation_v", "saturation_v must be a limit > 0 V (or none), got " + format_number(*s));
    return s;
}

bool stable(cd p, double Ts) { return Ts > 0.0 ? std::abs(p) < 1.0 : p.real() < 0.0; }

// Poles of A - k B K, ordered to follow `previous` (greedy nearest match).
Eigen::VectorXcd matched_poles(const Eigen::MatrixXd& A, const Eigen::MatrixXd& BK, double k,
                               const Eigen::VectorXcd* previous) {
    const Eigen::VectorXcd ev = poles(A - k * BK);
    if (!previous) return ev;
    const Eigen::Index n = ev.size();
    Eigen::VectorXcd out(n);
    std::vector<bool> used(static_cast<std::size_t>(n), false);
    for (Eigen::Index i = 0; i < n; ++i) {
        Eigen::Index best = -1;
        double d = kLocusInf;
        for (Eigen::Index j = 0; j < n; ++j)
            if (!used[static_cast<std::size_t>(j)] && std::abs(ev(j) - (*previous)(i)) < d) {
                d = std::abs(ev(j) - (*previous)(i));
                best = j;
            }
        used[static_cast<std::size_t>(best)] = true;
        out(i) = ev(best);
    }
    return out;
}

int unstable_count(const Eigen::VectorXcd& p, double Ts) {
    int c = 0;
    for (Eigen::Index i = 0; i < p.size(); ++i) c += stable(p(i), Ts) ? 0 : 1;
    return c;
}

void peak_input(const Eigen::VectorXd& t, const Eigen::MatrixXd& u, double& peak, double& t_peak) {
    peak = 0.0;
    t_peak = t.size() ? t(0) : 0.0;
    for (Eigen::Index i = 0; i < u.rows(); ++i) {
        const double a = u.row(i).cwiseAbs().maxCoeff();
        if (a > peak) {
            peak = a;
            t_peak = t(i);
        }
    }
}

}  // namespace

RootLocus root_locus(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                     const Eigen::Ref<const Eigen::MatrixXd>& K, double Ts, double k_max, int points) {
    check_abk(A, B, K);
    check_locus_ts(Ts);
    if (!(k_max >= 1.0) || k_max > 1e6)
        throw ValueError("k_max", "k_max must be a gain scale in [1, 1e6] (1 is the design), got " + format_number(k_max));
    if (points < 10 || points > 10000)
        throw ValueError("points", "points must be 10 .. 10000, got " + std::to_string(points));
    std::vector<double> ks;
    for (int i = 0; i < points; ++i) ks.push_back(k_max * static_cast<double>(i) / static_cast<double>(points - 1));
    for (int e = 0; e <= 30; ++e) {
        const double d = std::pow(10.0, -3.0 + 3.0 * static_cast<double>(e) / 30.0);  // 1e-3 .. 1
        ks.push_back(1.0 - d);
        if (1.0 + d <= k_max) ks.push_back(1.0 + d);
    }
    ks.push_back(1.0);
    std::sort(ks.begin(), ks.end());
    ks.erase(std::unique(ks.begin(), ks.end(), [](double a, double b) { return std::abs(a - b) < 1e-12; }), ks.end());
    for (double& k : ks) k = std::max(0.0, k);

    const Eigen::MatrixXd Ad = A, BK = B * K;
    RootLocus r;
    r.Ts = Ts;
    r.k = Eigen::Map<Eigen::VectorXd>(ks.data(), static_cast<Eigen::Index>(ks.size()));
    r.poles.resize(r.k.size(), A.rows());
    Eigen::VectorXcd prev;
    for (Eigen::Index i = 0; i < r.k.size(); ++i) {
        prev = matched_poles(Ad, BK, r.k(i), i ? &prev : nullptr);
        r.poles.row(i) = prev.transpose();
        if (r.k(i) == 1.0) r.design_index = i;
    }
    // Stability changes between grid points: bisect on k (the count of unstable poles).
    for (Eigen::Index i = 0; i + 1 < r.k.size(); ++i) {
        const Eigen::VectorXcd p0 = r.poles.row(i).transpose(), p1 = r.poles.row(i + 1).transpose();
        const int u0 = unstable_count(p0, Ts);
        if (u0 == unstable_count(p1, Ts)) continue;
        double lo = r.k(i), hi = r.k(i + 1);
        for (int it = 0; it < 60; ++it) {
            const double mid = 0.5 * (lo + hi);
            (unstable_count(poles(Ad - mid * BK), Ts) == u0 ? lo : hi) = mid;
        }
        const double kc = 0.5 * (lo + hi);
        const Eigen::VectorXcd pc = poles(Ad - kc * BK);
        // The pole nearest the boundary.
        Eigen::Index best = 0;
        double d = kLocusInf;
        for (Eigen::Index j = 0; j < pc.size(); ++j) {
            const double dist = Ts > 0.0 ? std::abs(std::abs(pc(j)) - 1.0) : std::abs(pc(j).real());
            if (dist < d) {
                d = dist;
                best = j;
            }
        }
        r.boundary_crossings.emplace_back(kc, pc(best));
    }
    return r;
}

std::vector<PoleDamping> damp(const Eigen::Ref<const Eigen::VectorXcd>& p, double Ts) {
    check_locus_ts(Ts);
    std::vector<PoleDamping> out;
    for (Eigen::Index i = 0; i < p.size(); ++i) {
        const cd z = p(i);
        if (!std::isfinite(z.real()) || !std::isfinite(z.imag()))
            throw NonFiniteError("poles", "pole " + std::to_string(i) + " is not finite");
        PoleDamping d{z, 0.0, 0.0, 0.0};
        if (Ts > 0.0 && std::abs(z) == 0.0) {
            d.natural_frequency_rad_s = kLocusInf;
            d.damping_ratio = 1.0;
            d.time_constant_s = 0.0;
        } else {
            const cd s = Ts > 0.0 ? std::log(z) / Ts : z;
            const double wn = std::abs(s);
            d.natural_frequency_rad_s = wn;
            d.damping_ratio = wn > 0.0 ? -s.real() / wn : -1.0;
            d.time_constant_s = s.real() != 0.0 ? -1.0 / s.real() : kLocusInf;
        }
        out.push_back(d);
    }
    return out;
}

ClosedLoopPreview closed_loop_initial(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                                      const Eigen::Ref<const Eigen::MatrixXd>& K, const Eigen::Ref<const Eigen::VectorXd>& x0,
                                      double duration_s, double dt_s, double Ts, Eigen::Index balanced_state, double band,
                                      std::optional<double> saturation_v) {
    check_abk(A, B, K);
    check_locus_ts(Ts);
    if (x0.size() != A.rows())
        throw DimensionError("x0", "x0 has " + std::to_string(x0.size()) + " entries but the model has n = " +
                                       std::to_string(A.rows()) + " states");
    require_finite("x0", x0);
    check_timing(duration_s, dt_s, Ts);
    check_state_index(balanced_state, A.rows(), "balanced_state");
    if (!(band > 0.0) || !std::isfinite(band))
        throw ValueError("band", "band must be > 0 (the balance band, in the balanced state's unit), got " +
                                     format_number(band));
    saturation_v = checked_saturation(saturation_v);

    const StateSpace cl(A - B * K, Eigen::MatrixXd::Zero(A.rows(), 1), {}, {}, Ts);
    const Response r = initial(cl, x0, duration_s, Ts > 0.0 ? 0.0 : dt_s);
    ClosedLoopPreview p;
    p.Ts = Ts;
    p.t = r.t;
    p.x = r.x;
    p.u = -(r.x * K.transpose());
    auto& f = p.figures;
    f.balanced_state = balanced_state;
    f.band = band;
    f.saturation_v = saturation_v;
    const Eigen::VectorXd y = p.x.col(balanced_state);
    for (Eigen::Index i = 0; i < y.size(); ++i)
        if (std::abs(y(i)) <= band) {
            f.balance_time_s = p.t(i);
            break;
        }
    if (!f.balance_time_s)
        f.balance_time_reason = "the linear loop's state " + std::to_string(balanced_state) + " is never within +-" +
                                format_number(band) + " in " + format_number(duration_s) + " s";
    const double y0 = y(0);
    if (y0 == 0.0) {
        f.overshoot_reason = "the balanced state starts at 0: there is no deviation to overshoot";
    } else {
        const double sgn = y0 > 0.0 ? 1.0 : -1.0;
        const double past = std::max(0.0, (-sgn * y).maxCoeff());
        f.overshoot_percent = 100.0 * past / std::abs(y0);
    }
    peak_input(p.t, p.u, f.peak_abs_u_v, f.peak_u_time_s);
    f.exceeds_saturation = saturation_v && f.peak_abs_u_v > *saturation_v;
    return p;
}

StepPreview closed_loop_step(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                             const Eigen::Ref<const Eigen::MatrixXd>& K, double duration_s, double dt_s, double Ts,
                             Eigen::Index ref_state, double reference, std::optional<double> saturation_v) {
    check_abk(A, B, K);
    check_locus_ts(Ts);
    check_timing(duration_s, dt_s, Ts);
    check_state_index(ref_state, A.rows(), "ref_state");
    if (!std::isfinite(reference) || reference == 0.0)
        throw ValueError("reference", "the step's size must be a finite nonzero number, got " + format_number(reference));
    saturation_v = checked_saturation(saturation_v);
    const Eigen::Index n = A.rows();
    const Eigen::MatrixXd Acl = A - B * K;
    const Eigen::VectorXd Bref = B * K.col(ref_state) * reference;  // x' = Acl x + B K e_ref r
    const StateSpace cl(Acl, Bref, {}, {}, Ts);
    const Response r = step(cl, duration_s, Ts > 0.0 ? 0.0 : dt_s, 0);
    StepPreview p;
    p.Ts = Ts;
    p.t = r.t;
    p.x = r.x;
    Eigen::VectorXd r_vec = Eigen::VectorXd::Zero(n);
    r_vec(ref_state) = reference;
    p.u = -((p.x.rowwise() - r_vec.transpose()) * K.transpose());
    auto& f = p.figures;
    f.ref_state = ref_state;
    f.reference = reference;
    f.saturation_v = saturation_v;
    const Eigen::VectorXd y = p.x.col(ref_state);
    f.final_value = y(y.size() - 1);
    // Steady state of the stable loop: continuous 0 = Acl x + Bref, discrete x = Acl x + Bref.
    const Eigen::MatrixXd M = Ts > 0.0 ? Eigen::MatrixXd(Eigen::MatrixXd::Identity(n, n) - Acl) : Eigen::MatrixXd(-Acl);
    const Eigen::FullPivLU<Eigen::MatrixXd> lu(M);
    f.steady_state = lu.isInvertible() ? lu.solve(Bref)(ref_state) : std::numeric_limits<double>::quiet_NaN();
    const double xs = f.steady_state;
    if (std::isfinite(xs) && xs != 0.0) {
        const double sgn = xs > 0.0 ? 1.0 : -1.0;
        f.overshoot_percent = 100.0 * std::max(0.0, (sgn * (y.array() - xs)).maxCoeff()) / std::abs(xs);
        Eigen::Index last_out = -1;
        for (Eigen::Index i = 0; i < y.size(); ++i)
            if (std::abs(y(i) - xs) > 0.02 * std::abs(xs)) last_out = i;
        if (last_out < y.size() - 1) f.settling_time_s = last_out < 0 ? p.t(0) : p.t(last_out + 1);
    }
    peak_input(p.t, p.u, f.peak_abs_u_v, f.peak_u_time_s);
    f.exceeds_saturation = saturation_v && f.peak_abs_u_v > *saturation_v;
    return p;
}

}  // namespace fulcrum::core
