#pragma once
// Run metrics on sampled signals (shared/REFERENCE.md, "Metric definitions"):
//   balance time t_b and balance deviation index I_p (seed 000), the mean / RMS-4 / RMS-6
//   steady-state spreads (seed 001, section 6.2), step-response figures (seed 003, 5.3.4),
//   MSE (seed 000) and FitPercent (seed 003, eq. 21).
//
// Every metric is either a value or "undefined" with a reason: a run that never balances has
// no t_b, a run shorter than t_b + 10 s has no I_p. Never a made-up number.
//
// Inputs: t [s] and y, same length, t strictly increasing, every value finite. Violations throw
// DimensionError / ValueError / NonFiniteError (core/control/errors.hpp) naming "t", "y", "band", ...
#include <Eigen/Dense>
#include <limits>
#include <optional>
#include <string>
#include <utility>

namespace fulcrum::core {

// A metric value, or nullopt with the reason it is undefined.
struct Metric {
    std::optional<double> value;
    std::string reason;  // empty when value is set

    bool defined() const { return value.has_value(); }
    static Metric of(double v) { return Metric{v, ""}; }
    static Metric undefined(std::string why) { return Metric{std::nullopt, std::move(why)}; }
};

using SignalRef = Eigen::Ref<const Eigen::VectorXd>;

// Throws unless t and y have the same non-zero length, are finite and t is strictly increasing.
// The errors name t_field / y_field.
void validate_signal(const SignalRef& t, const SignalRef& y, const std::string& t_field = "t",
                     const std::string& y_field = "y");

// Balance time: the first sample time t[k] with |y[k]| <= band (seed 000, literally: the first
// such sample, even if y leaves the band again). band > 0 (ValueError "band").
// Undefined "never within +-0.05 of zero" when no sample is in the band.
Metric balance_time(const SignalRef& t, const SignalRef& y, double band = 0.05);

// Balance deviation index I_p = (1/W) * integral from t_b to t_b + W of |y| dt, W = window_s
// (seed 000: W = 10 s). The integral is the trapezoid rule on |y| at the samples; at the two
// window ends y is linearly interpolated between its neighbouring samples (then |.| taken).
// Undefined when the run ends before t_b + W (the reason gives both times; a last sample
// within 1e-9 s relative of t_b + W counts as reaching it) or when t_b is outside the run.
// window_s > 0 (ValueError "window_s").
Metric deviation_index(const SignalRef& t, const SignalRef& y, double t_b, double window_s = 10.0);
// As above; undefined ("no balance time: ...") when t_b is undefined.
Metric deviation_index(const SignalRef& t, const SignalRef& y, const Metric& t_b, double window_s = 10.0);

// Steady-state spreads of seed 001, section 6.2, over the samples with t_from <= t <= t_to:
// centre the window's samples by their (sample) mean, split into those above zero and those
// below zero (exact zeros belong to neither), then
//   mean = mean(above) - mean(below)
//   rms4 = mean(above^4)^(1/4) + mean(|below|^4)^(1/4)
//   rms6 = mean(above^6)^(1/6) + mean(|below|^6)^(1/6)
// each mean over its own subset. Undefined (all three, same reason) when the window has fewer
// than 2 samples or either side is empty.
struct Spreads {
    Metric mean, rms4, rms6;
    Eigen::Index samples = 0, above = 0, below = 0;  // counts in the window
};
Spreads spreads(const SignalRef& t, const SignalRef& y, double t_from,
                double t_to = std::numeric_limits<double>::infinity());

// max |y| over the samples with t >= t_from; undefined when there are none.
Metric max_abs(const SignalRef& t, const SignalRef& y, double t_from = -std::numeric_limits<double>::infinity());

// Whether y stayed balanced after t_from (normally t_b): the time it spent outside the band
// |y| <= band from t_from to the run's last sample. Between two samples y is taken as linear,
// so an exit or re-entry between them is placed at the interpolated crossing:
//   time_out_s     total time with |y| > band                                    [s]
//   longest_out_s  the longest single excursion                                  [s]
//   first_exit_s   when y first left the band after t_from (undefined: never)    [s]
//   exits          how many times it left
//   in_band_at_end |y| <= band at the last sample
//   duration_s     t_end - t_from                                                [s]
// A seesaw that enters the band at t_b = 0.25 s and swings on through level onto its other
// stop has time_out_s of nearly the whole run; a balanced one 0. Undefined (time_out_s,
// longest_out_s, in_band_at_end) when t_from is after the last sample. band > 0.
struct BandStay {
    Metric time_out_s, longest_out_s, first_exit_s;
    Eigen::Index exits = 0;
    std::optional<bool> in_band_at_end;
    double duration_s = 0.0;
};
BandStay band_stay(const SignalRef& t, const SignalRef& y, double band, double t_from);

// Pass/fail of max |y| (t >= t_from) <= limit (seed 001: arm within 30 deg, pendulum within
// 3 deg). limit > 0 (ValueError "limit"). pass is nullopt when max_abs is undefined.
struct LimitCheck {
    double limit = 0.0;
    Metric max_abs;
    std::optional<bool> pass;
};
LimitCheck within_limit(const SignalRef& t, const SignalRef& y, double limit,
                        double t_from = -std::numeric_limits<double>::infinity());

// Step response figures (seed 003, 5.3.4) of y for a step of the reference from y0 to y_ref at
// t_step, computed from the samples with t >= t_step, like MATLAB's stepinfo:
//   final_value    mean of y over the last 10 % of the window's duration (t_end - t_step);
//   rise_time      10 % -> 90 % of the way from y0 to final_value (first crossings, linearly
//                  interpolated between samples), seconds;
//   settling_time  from t_step until y stays within 2 % of |final_value - y0| around
//                  final_value (the crossing after the last sample outside, interpolated);
//                  undefined when the last sample is still outside;
//   overshoot_percent  100 * (peak - final_value) / (final_value - y0), peak taken in the
//                  direction of the step, 0 when y never passes final_value;
//   offset         steady-state error final_value - y_ref; undefined unless the run is steady
//                  at its end: every sample of the last 10 % within 2 % of |y_ref - y0| of
//                  final_value.
// rise/settling/overshoot are undefined when the response does not move toward y_ref
// (final_value - y0 of the wrong sign or below 1e-9 |y_ref - y0|). y_ref != y0 (ValueError
// "y_ref"); fewer than 3 samples after t_step makes everything undefined.
struct StepResponse {
    Metric rise_time, settling_time, overshoot_percent, offset, final_value;
    Metric peak_value, peak_time;  // extreme in the step's direction; peak_time since t_step
};
StepResponse step_response(const SignalRef& t, const SignalRef& y, double t_step, double y0, double y_ref);

// Mean squared error (1/n) sum (a_i - b_i)^2 (seed 000). Same non-zero length, finite
// (errors name "a" / "b").
double mse(const SignalRef& a, const SignalRef& b);

// FitPercent = 100 (1 - NRMSE). Two normalizations:
//   matlab   MATLAB's (System Identification Toolbox, compare/goodnessOfFit 'NRMSE'):
//            NRMSE = ||y - yhat|| / ||y - mean(y)||; undefined for a constant y.
//   seed003  seed 003 eq. (21): NRMSE = sqrt(mean((y - yhat)^2)) / |mean(y)|; undefined when
//            mean(y) = 0. (The seed writes mean(y); we take its magnitude so a signal with a
//            negative mean is not rated above 100 %.)
// y = measured, yhat = simulated (errors name "measured" / "simulated").
enum class FitNormalization { matlab, seed003 };
Metric fit_percent(const SignalRef& measured, const SignalRef& simulated,
                   FitNormalization normalization = FitNormalization::matlab);

}  // namespace fulcrum::core
