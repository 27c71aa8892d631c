#include "core/metrics/metrics.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "core/control/errors.hpp"

namespace fulcrum::core {

namespace {

// Short form of a number for reasons and messages: "1.78", "0.05", "1e-06".
std::string num(double x) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.6g", x);
    return buf;
}

void require_finite_scalar(const std::string& field, double x) {
    if (!std::isfinite(x)) throw NonFiniteError(field, field + " must be finite, got " + num(x));
}

void require_positive_scalar(const std::string& field, double x) {
    require_finite_scalar(field, x);
    if (!(x > 0.0)) throw ValueError(field, field + " must be > 0, got " + num(x));
}

void require_finite_vector(const std::string& field, const SignalRef& v) {
    for (Eigen::Index i = 0; i < v.size(); ++i)
        if (!std::isfinite(v(i)))
            throw NonFiniteError(field, field + "[" + std::to_string(i) + "] is " + num(v(i)) +
                                            "; every sample must be finite");
}

void require_same_length(const SignalRef& a, const SignalRef& b, const std::string& fa, const std::string& fb) {
    if (a.size() == 0) throw DimensionError(fa, fa + " is empty; at least one sample is needed");
    if (b.size() != a.size())
        throw DimensionError(fb, fb + " has " + std::to_string(b.size()) + " samples but " + fa + " has " +
                                     std::to_string(a.size()));
}

// y linearly interpolated at time x, t[0] <= x <= t[n-1].
double interp(const SignalRef& t, const SignalRef& y, double x) {
    const Eigen::Index n = t.size();
    if (x <= t(0)) return y(0);
    if (x >= t(n - 1)) return y(n - 1);
    const double* begin = t.data();
    // t may be a strided Ref; fall back to a linear scan when it is not contiguous.
    Eigen::Index k;
    if (t.innerStride() == 1) {
        k = std::upper_bound(begin, begin + n, x) - begin;  // t[k-1] <= x < t[k]
    } else {
        k = 1;
        while (k < n && t(k) <= x) ++k;
    }
    const double f = (x - t(k - 1)) / (t(k) - t(k - 1));
    return y(k - 1) + f * (y(k) - y(k - 1));
}

// Time at which the straight line between (ta, ya) and (tb, yb) reaches level L.
double crossing(double ta, double ya, double tb, double yb, double L) {
    if (yb == ya) return tb;
    return ta + (L - ya) / (yb - ya) * (tb - ta);
}

// On a validated (strictly increasing) t the samples of a window t_from <= t <= t_to are one
// index range: its ends by bisection instead of a test at every sample. first_at(t, x) is
// the first i with t(i) >= x, first_after(t, x) the first with t(i) > x (n when none).
Eigen::Index first_at(const SignalRef& t, double x) {
    Eigen::Index lo = 0, hi = t.size();
    while (lo < hi) {
        const Eigen::Index mid = lo + (hi - lo) / 2;
        if (t(mid) >= x) hi = mid;
        else lo = mid + 1;
    }
    return lo;
}

Eigen::Index first_after(const SignalRef& t, double x) {
    Eigen::Index lo = 0, hi = t.size();
    while (lo < hi) {
        const Eigen::Index mid = lo + (hi - lo) / 2;
        if (t(mid) > x) hi = mid;
        else lo = mid + 1;
    }
    return lo;
}

// The checks of validate_signal as one branch-free pass (no early exit, so the compiler can
// keep it in registers and vectorize it): a run's metrics validate the same 600,001-sample
// time column a dozen times. x - x == 0 exactly when x is finite; t strictly increasing
// between a finite first and last sample is finite throughout (a NaN fails the comparison).
bool plainly_valid(const SignalRef& t, const SignalRef& y) {
    const Eigen::Index n = t.size();
    if (n == 0 || y.size() != n) return false;
    unsigned ok = (t(0) - t(0) == 0.0) & (t(n - 1) - t(n - 1) == 0.0);
    for (Eigen::Index i = 1; i < n; ++i) ok &= static_cast<unsigned>(t(i) > t(i - 1));
    for (Eigen::Index i = 0; i < n; ++i) ok &= static_cast<unsigned>(y(i) - y(i) == 0.0);
    return ok != 0;
}

}  // namespace

void validate_signal(const SignalRef& t, const SignalRef& y, const std::string& t_field, const std::string& y_field) {
    if (plainly_valid(t, y)) return;
    // Something is wrong: find the first violation, in the order the errors are documented.
    require_same_length(t, y, t_field, y_field);
    require_finite_vector(t_field, t);
    require_finite_vector(y_field, y);
    for (Eigen::Index i = 1; i < t.size(); ++i)
        if (!(t(i) > t(i - 1)))
            throw ValueError(t_field, t_field + " must be strictly increasing: " + t_field + "[" + std::to_string(i) +
                                          "] = " + num(t(i)) + " <= " + t_field + "[" + std::to_string(i - 1) +
                                          "] = " + num(t(i - 1)));
}

Metric balance_time(const SignalRef& t, const SignalRef& y, double band) {
    validate_signal(t, y);
    require_positive_scalar("band", band);
    for (Eigen::Index i = 0; i < y.size(); ++i)
        if (std::abs(y(i)) <= band) return Metric::of(t(i));
    return Metric::undefined("never within +-" + num(band) + " of zero (run from t = " + num(t(0)) + " s to " +
                             num(t(t.size() - 1)) + " s)");
}

namespace {

// deviation_index on signals and arguments already checked.
Metric deviation_index_checked(const SignalRef& t, const SignalRef& y, double t_b, double window_s) {
    const Eigen::Index n = t.size();
    const double t_first = t(0), t_last = t(n - 1);
    if (t_b < t_first || t_b > t_last)
        return Metric::undefined("t_b = " + num(t_b) + " s is outside the run (t from " + num(t_first) + " s to " +
                                 num(t_last) + " s)");
    double t_end = t_b + window_s;
    const double tol = 1e-9 * std::max(1.0, std::abs(t_end));
    if (t_last < t_end - tol)
        return Metric::undefined("the run ends at t = " + num(t_last) + " s, before t_b + window_s = " + num(t_b) +
                                 " + " + num(window_s) + " = " + num(t_end) + " s");
    t_end = std::min(t_end, t_last);

    double integral = 0.0;
    double t_prev = t_b, a_prev = std::abs(interp(t, y, t_b));
    for (Eigen::Index i = 0; i < n; ++i) {
        if (t(i) <= t_b) continue;
        if (t(i) >= t_end) break;
        const double a = std::abs(y(i));
        integral += 0.5 * (a + a_prev) * (t(i) - t_prev);
        t_prev = t(i);
        a_prev = a;
    }
    integral += 0.5 * (std::abs(interp(t, y, t_end)) + a_prev) * (t_end - t_prev);
    return Metric::of(integral / window_s);
}

}  // namespace

Metric deviation_index(const SignalRef& t, const SignalRef& y, double t_b, double window_s) {
    validate_signal(t, y);
    require_finite_scalar("t_b", t_b);
    require_positive_scalar("window_s", window_s);
    return deviation_index_checked(t, y, t_b, window_s);
}

Metric deviation_index(const SignalRef& t, const SignalRef& y, const Metric& t_b, double window_s) {
    validate_signal(t, y);
    require_positive_scalar("window_s", window_s);
    if (!t_b.defined()) return Metric::undefined("no balance time: " + t_b.reason);
    require_finite_scalar("t_b", *t_b.value);
    return deviation_index_checked(t, y, *t_b.value, window_s);
}

Spreads spreads(const SignalRef& t, const SignalRef& y, double t_from, double t_to) {
    validate_signal(t, y);
    if (std::isnan(t_from)) throw NonFiniteError("t_from", "t_from is NaN");
    if (std::isnan(t_to)) throw NonFiniteError("t_to", "t_to is NaN");
    Spreads s;
    // The window's samples in index order, as a test of every sample would visit them.
    const Eigen::Index lo = first_at(t, t_from), hi = std::max(lo, first_after(t, t_to));
    double sum = 0.0;
    for (Eigen::Index i = lo; i < hi; ++i) sum += y(i);
    s.samples = hi - lo;
    auto undefined = [&s](const std::string& why) {
        s.mean = s.rms4 = s.rms6 = Metric::undefined(why);
        return s;
    };
    const std::string window = "t from " + num(t_from) + " s to " + (std::isinf(t_to) ? "the end" : num(t_to) + " s");
    if (s.samples < 2)
        return undefined("the window (" + window + ") has " + std::to_string(s.samples) +
                         " sample(s); at least 2 are needed");
    const double centre = sum / static_cast<double>(s.samples);
    double a1 = 0, a4 = 0, a6 = 0, b1 = 0, b4 = 0, b6 = 0;
    Eigen::Index above = 0, below = 0;
    // Without branches (the sign of a centred noisy signal is a coin toss for the branch
    // predictor): a sample on the other side adds +0.0, which leaves these sums of
    // non-negative terms exactly as they were.
    for (Eigen::Index i = lo; i < hi; ++i) {
        const double x = y(i) - centre;
        const double x2 = x * x, x4 = x2 * x2, x6 = x4 * x2;
        const bool up = x > 0, down = x < 0;
        above += up;
        below += down;
        a1 += up ? x : 0.0;
        a4 += up ? x4 : 0.0;
        a6 += up ? x6 : 0.0;
        b1 += down ? -x : 0.0;
        b4 += down ? x4 : 0.0;
        b6 += down ? x6 : 0.0;
    }
    s.above = above;
    s.below = below;
    if (s.above == 0 || s.below == 0)
        return undefined("the centred signal has no samples " + std::string(s.above == 0 ? "above" : "below") +
                         " zero in the window (" + window + ")");
    const double na = static_cast<double>(s.above), nb = static_cast<double>(s.below);
    s.mean = Metric::of(a1 / na + b1 / nb);
    s.rms4 = Metric::of(std::pow(a4 / na, 0.25) + std::pow(b4 / nb, 0.25));
    s.rms6 = Metric::of(std::pow(a6 / na, 1.0 / 6.0) + std::pow(b6 / nb, 1.0 / 6.0));
    return s;
}

Metric max_abs(const SignalRef& t, const SignalRef& y, double t_from) {
    validate_signal(t, y);
    if (std::isnan(t_from)) throw NonFiniteError("t_from", "t_from is NaN");
    const Eigen::Index lo = first_at(t, t_from), n = t.size();
    if (lo == n) return Metric::undefined("no samples at or after t = " + num(t_from) + " s (the run ends at t = " +
                                          num(t(n - 1)) + " s)");
    // A maximum is exact in any order: Eigen's vectorized reduction gives the same value.
    return Metric::of(y.segment(lo, n - lo).cwiseAbs().maxCoeff());
}

BandStay band_stay(const SignalRef& t, const SignalRef& y, double band, double t_from) {
    validate_signal(t, y);
    require_positive_scalar("band", band);
    if (std::isnan(t_from)) throw NonFiniteError("t_from", "t_from is NaN");
    BandStay s;
    const Eigen::Index n = t.size(), lo = first_at(t, t_from);
    if (lo == n) {
        const std::string why = "no samples at or after t = " + num(t_from) + " s (the run ends at t = " + num(t(n - 1)) + " s)";
        s.time_out_s = s.longest_out_s = s.first_exit_s = Metric::undefined(why);
        return s;
    }
    // Walk the piecewise-linear signal from t_from (or the first sample after it) to the end;
    // an excursion starts where |y| crosses the band upward and ends where it crosses back.
    const double t0 = std::max(t_from, t(0));
    double y_prev = lo > 0 ? interp(t, y, t0) : y(lo);
    double t_prev = t0;
    bool out = std::abs(y_prev) > band;
    double total = 0.0, longest = 0.0, since = t0;
    std::optional<double> first_exit;
    if (out) {
        s.exits = 1;
        first_exit = t0;
    }
    // Where the segment from (ta, ya) to (tb, yb) crosses |y| = band (the side it crosses).
    auto crossing = [&](double ta, double ya, double tb, double yb) {
        const double level = (ya > band || yb > band) ? band : -band;
        const double d = yb - ya;
        const double f = d == 0.0 ? 0.0 : std::clamp((level - ya) / d, 0.0, 1.0);
        return ta + f * (tb - ta);
    };
    for (Eigen::Index i = lo; i < n; ++i) {
        const double ti = t(i), yi = y(i);
        if (ti <= t_prev) {
            y_prev = yi;
            continue;
        }
        const bool now_out = std::abs(yi) > band;
        if (out && !now_out) {
            const double tc = crossing(t_prev, y_prev, ti, yi);
            total += tc - since;
            longest = std::max(longest, tc - since);
        } else if (!out && now_out) {
            since = crossing(t_prev, y_prev, ti, yi);
            ++s.exits;
            if (!first_exit) first_exit = since;
        } else if (out && now_out && (y_prev > band) != (yi > band)) {
            // Through the band from one side to the other within one sample interval: the
            // time inside (between the two crossings) is not out.
            const double slope = (yi - y_prev) / (ti - t_prev);
            const double in_from = t_prev + (std::copysign(band, y_prev) - y_prev) / slope;
            const double in_to = t_prev + (std::copysign(band, yi) - y_prev) / slope;
            total += in_from - since;
            longest = std::max(longest, in_from - since);
            since = in_to;
            ++s.exits;
        }
        out = now_out;
        t_prev = ti;
        y_prev = yi;
    }
    const double t_end = t(n - 1);
    if (out) {
        total += t_end - since;
        longest = std::max(longest, t_end - since);
    }
    s.time_out_s = Metric::of(total);
    s.longest_out_s = Metric::of(longest);
    s.first_exit_s = first_exit ? Metric::of(*first_exit)
                                : Metric::undefined("never left the +-" + num(band) + " band after t = " + num(t0) + " s");
    s.in_band_at_end = !out;
    s.duration_s = t_end - t0;
    return s;
}

LimitCheck within_limit(const SignalRef& t, const SignalRef& y, double limit, double t_from) {
    require_positive_scalar("limit", limit);
    LimitCheck c;
    c.limit = limit;
    c.max_abs = max_abs(t, y, t_from);
    if (c.max_abs.defined()) c.pass = *c.max_abs.value <= limit;
    return c;
}

StepResponse step_response(const SignalRef& t, const SignalRef& y, double t_step, double y0, double y_ref) {
    validate_signal(t, y);
    require_finite_scalar("t_step", t_step);
    require_finite_scalar("y0", y0);
    require_finite_scalar("y_ref", y_ref);
    if (y_ref == y0) throw ValueError("y_ref", "y_ref must differ from y0 (both " + num(y0) + "): there is no step");
    StepResponse r;
    const Eigen::Index n = t.size();
    Eigen::Index k0 = 0;
    while (k0 < n && t(k0) < t_step) ++k0;
    if (n - k0 < 3) {
        const Metric u = Metric::undefined("only " + std::to_string(n - k0) + " sample(s) at or after t_step = " +
                                           num(t_step) + " s; at least 3 are needed");
        r.rise_time = r.settling_time = r.overshoot_percent = r.offset = r.final_value = r.peak_value = r.peak_time = u;
        return r;
    }
    const double step = y_ref - y0;
    const double t_end = t(n - 1);
    const double tail_from = t_end - 0.1 * (t_end - t_step);
    double sum = 0.0;
    Eigen::Index count = 0;
    for (Eigen::Index i = k0; i < n; ++i)
        if (t(i) >= tail_from) {
            sum += y(i);
            ++count;
        }
    const double final_value = sum / static_cast<double>(count);
    r.final_value = Metric::of(final_value);

    double tail_spread = 0.0;
    for (Eigen::Index i = k0; i < n; ++i)
        if (t(i) >= tail_from) tail_spread = std::max(tail_spread, std::abs(y(i) - final_value));
    if (tail_spread <= 0.02 * std::abs(step))
        r.offset = Metric::of(final_value - y_ref);
    else
        r.offset = Metric::undefined("not steady at the end of the run: over the last 10 % (t >= " + num(tail_from) +
                                     " s) y moves up to " + num(tail_spread) + " from its mean " + num(final_value) +
                                     ", more than 2 % of the step |y_ref - y0| = " + num(std::abs(step)));

    const double moved = final_value - y0;
    const bool moves = moved * step > 0 && std::abs(moved) >= 1e-9 * std::abs(step);
    const double dir = moves ? (moved > 0 ? 1.0 : -1.0) : (step > 0 ? 1.0 : -1.0);
    Eigen::Index kp = k0;
    for (Eigen::Index i = k0; i < n; ++i)
        if (dir * y(i) > dir * y(kp)) kp = i;
    r.peak_value = Metric::of(y(kp));
    r.peak_time = Metric::of(t(kp) - t_step);

    if (!moves) {
        const Metric u = Metric::undefined("the response does not move toward the reference: final value " +
                                           num(final_value) + ", start y0 = " + num(y0) + ", reference " + num(y_ref));
        r.rise_time = r.settling_time = r.overshoot_percent = u;
        return r;
    }

    // Rise time: first crossings of 10 % and 90 % of the way from y0 to the final value.
    auto first_crossing = [&](double level) -> std::optional<double> {
        const double L = y0 + level * moved;
        for (Eigen::Index i = k0; i < n; ++i)
            if (dir * y(i) >= dir * L) return i == k0 ? t(i) : crossing(t(i - 1), y(i - 1), t(i), y(i), L);
        return std::nullopt;
    };
    const auto t10 = first_crossing(0.1), t90 = first_crossing(0.9);
    if (t10 && t90)
        r.rise_time = Metric::of(*t90 - *t10);
    else
        r.rise_time = Metric::undefined("y never reaches " + std::string(t10 ? "90" : "10") +
                                        " % of the way from y0 = " + num(y0) + " to the final value " +
                                        num(final_value));

    const double ov = 100.0 * (y(kp) - final_value) / moved;
    r.overshoot_percent = Metric::of(std::max(0.0, ov));

    // Settling time: after the last sample outside +-2 % of |final - y0| around the final value.
    const double band = 0.02 * std::abs(moved);
    Eigen::Index last_out = -1;
    for (Eigen::Index i = k0; i < n; ++i)
        if (std::abs(y(i) - final_value) > band) last_out = i;
    if (last_out < 0) {
        r.settling_time = Metric::of(t(k0) - t_step);
    } else if (last_out == n - 1) {
        r.settling_time = Metric::undefined("y is still outside +-2 % of the final value " + num(final_value) +
                                            " at the end of the run (t = " + num(t_end) + " s)");
    } else {
        const Eigen::Index i = last_out;
        const double L = y(i) > final_value ? final_value + band : final_value - band;
        r.settling_time = Metric::of(crossing(t(i), y(i), t(i + 1), y(i + 1), L) - t_step);
    }
    return r;
}

double mse(const SignalRef& a, const SignalRef& b) {
    require_same_length(a, b, "a", "b");
    require_finite_vector("a", a);
    require_finite_vector("b", b);
    return (a - b).squaredNorm() / static_cast<double>(a.size());
}

Metric fit_percent(const SignalRef& measured, const SignalRef& simulated, FitNormalization normalization) {
    require_same_length(measured, simulated, "measured", "simulated");
    require_finite_vector("measured", measured);
    require_finite_vector("simulated", simulated);
    const double n = static_cast<double>(measured.size());
    const double mean = measured.mean();
    const double err = (measured - simulated).norm();
    if (normalization == FitNormalization::matlab) {
        const double dev = (measured.array() - mean).matrix().norm();
        if (!(dev > 0.0))
            return Metric::undefined("the measured signal is constant (" + num(mean) +
                                     "): MATLAB's NRMSE divides by ||y - mean(y)|| = 0");
        return Metric::of(100.0 * (1.0 - err / dev));
    }
    if (mean == 0.0)
        return Metric::undefined("the measured signal has mean 0: seed 003's NRMSE divides by mean(y)");
    return Metric::of(100.0 * (1.0 - (err / std::sqrt(n)) / std::abs(mean)));
}

}  // namespace fulcrum::core
