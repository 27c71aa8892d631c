#include <catch2/catch.hpp>

#include <cmath>
#include <functional>

#include "core/control/errors.hpp"
#include "core/metrics/metrics.hpp"

using namespace fulcrum::core;
using Catch::Matchers::Contains;

namespace {

constexpr double kPi = 3.14159265358979323846;

// t_k = t0 + k dt, k = 0..n-1, and y_k = f(t_k).
struct Trace {
    Eigen::VectorXd t, y;
};
Trace sample(double t0, double dt, Eigen::Index n, const std::function<double(double)>& f) {
    Trace r{Eigen::VectorXd(n), Eigen::VectorXd(n)};
    for (Eigen::Index k = 0; k < n; ++k) {
        r.t(k) = t0 + static_cast<double>(k) * dt;
        r.y(k) = f(r.t(k));
    }
    return r;
}

template <class E>
void expect_throw_field(const std::function<void()>& f, const std::string& field) {
    try {
        f();
        FAIL("no exception, expected one naming " << field);
    } catch (const E& e) {
        CHECK(e.field() == field);
    }
}

}  // namespace

TEST_CASE("balance time and deviation index of an exponential decay match the closed form", "[metrics]") {
    const double a = 0.3, tau = 0.5, band = 0.05, W = 10.0, dt = 1e-3;
    const Trace r = sample(0.0, dt, 20001, [&](double t) { return a * std::exp(-t / tau); });

    const Metric t_b = balance_time(r.t, r.y, band);
    REQUIRE(t_b.defined());
    CHECK(t_b.reason.empty());
    const double exact = tau * std::log(a / band);  // 0.89588 s
    // The first sample at or after the exact crossing.
    CHECK(*t_b.value >= exact);
    CHECK(*t_b.value - exact < dt);
    CHECK(*t_b.value == Approx(std::ceil(exact / dt) * dt).margin(1e-12));

    const Metric I_p = deviation_index(r.t, r.y, t_b, W);
    REQUIRE(I_p.defined());
    const double tb = *t_b.value;
    const double closed = a * tau / W * (std::exp(-tb / tau) - std::exp(-(tb + W) / tau));
    // Trapezoid error ~ dt^2 / (12 tau^2) = 3.3e-7 relative.
    CHECK(std::abs(*I_p.value - closed) / closed < 5e-7);

    // A t_b off the grid: the window ends are interpolated, still within the trapezoid error.
    const double tb2 = 1.2345;
    const Metric I2 = deviation_index(r.t, r.y, tb2, 5.0);
    REQUIRE(I2.defined());
    const double closed2 = a * tau / 5.0 * (std::exp(-tb2 / tau) - std::exp(-(tb2 + 5.0) / tau));
    CHECK(std::abs(*I2.value - closed2) / closed2 < 5e-7);
}

TEST_CASE("balance time is literally the first sample in the band", "[metrics]") {
    // Dips into the band at t = 0.2, leaves it again, then settles: t_b = 0.2.
    Eigen::VectorXd t(6), y(6);
    t << 0, 0.1, 0.2, 0.3, 0.4, 0.5;
    y << 0.5, 0.2, -0.05, 0.3, 0.01, 0.0;
    const Metric t_b = balance_time(t, y);
    REQUIRE(t_b.defined());
    CHECK(*t_b.value == 0.2);
    CHECK(*balance_time(t, y, 0.6).value == 0.0);
}

TEST_CASE("undefined balance time and deviation index carry their reasons", "[metrics]") {
    const Trace never = sample(0.0, 0.01, 1001, [](double t) { return 0.2 + 0.01 * std::sin(t); });
    const Metric t_b = balance_time(never.t, never.y);
    CHECK_FALSE(t_b.defined());
    CHECK_THAT(t_b.reason, Contains("never within +-0.05 of zero"));
    const Metric I_p = deviation_index(never.t, never.y, t_b);
    CHECK_FALSE(I_p.defined());
    CHECK_THAT(I_p.reason, Contains("no balance time"));

    // Balanced at 0.896 s but the run stops at 5 s: no I_p, and the reason gives both times.
    const Trace short_run = sample(0.0, 1e-3, 5001, [](double t) { return 0.3 * std::exp(-t / 0.5); });
    const Metric tb = balance_time(short_run.t, short_run.y);
    REQUIRE(tb.defined());
    const Metric ip = deviation_index(short_run.t, short_run.y, tb, 10.0);
    CHECK_FALSE(ip.defined());
    CHECK_THAT(ip.reason, Contains("the run ends at t = 5 s"));
    CHECK_THAT(ip.reason, Contains("10.896 s"));
    // Ending exactly at t_b + W is enough.
    CHECK(deviation_index(short_run.t, short_run.y, 1.0, 4.0).defined());
}

TEST_CASE("spreads of a sinusoid: 4A/pi, 2A (3/8)^(1/4), 2A (5/16)^(1/6)", "[metrics]") {
    // A sin(w t) + c over 10 whole periods, sampled at half-step phases (no sample exactly on
    // a zero crossing); the mean c is removed by the centring.
    const double A = 2.0, c = 0.7, w = 2 * kPi, dt = 1e-4;
    const Eigen::Index n = 100000;
    const Trace r = sample(0.5 * dt, dt, n, [&](double t) { return c + A * std::sin(w * t); });
    const Spreads s = spreads(r.t, r.y, 0.0);
    REQUIRE(s.mean.defined());
    REQUIRE(s.rms4.defined());
    REQUIRE(s.rms6.defined());
    CHECK(s.samples == n);
    CHECK(s.above == n / 2);
    CHECK(s.below == n / 2);
    const double mean = 4 * A / kPi, rms4 = 2 * A * std::pow(3.0 / 8.0, 0.25), rms6 = 2 * A * std::pow(5.0 / 16.0, 1.0 / 6.0);
    // Sampling error of mean(above) is (pi^2 / 24) / M^2 with M = 5000 samples per half period.
    CHECK(std::abs(*s.mean.value - mean) / mean < 1e-7);
    CHECK(std::abs(*s.rms4.value - rms4) / rms4 < 1e-9);
    CHECK(std::abs(*s.rms6.value - rms6) / rms6 < 1e-9);

    // A window of 2 whole periods gives the same; t_to bounds it.
    const Spreads w2 = spreads(r.t, r.y, 3.0, 5.0);
    CHECK(w2.samples == 20000);
    CHECK(std::abs(*w2.rms4.value - rms4) / rms4 < 1e-9);
}

TEST_CASE("undefined spreads: one-sided signal, too few samples", "[metrics]") {
    const Trace flat = sample(0.0, 0.01, 100, [](double) { return 0.5; });
    const Spreads s = spreads(flat.t, flat.y, 0.0);
    CHECK_FALSE(s.mean.defined());
    CHECK_FALSE(s.rms4.defined());
    CHECK_FALSE(s.rms6.defined());
    CHECK_THAT(s.mean.reason, Contains("no samples above zero"));

    const Trace r = sample(0.0, 0.1, 11, [](double t) { return std::sin(t); });
    const Spreads one = spreads(r.t, r.y, 0.95);  // only t = 1.0
    CHECK_FALSE(one.rms6.defined());
    CHECK_THAT(one.rms6.reason, Contains("1 sample(s); at least 2 are needed"));
}

TEST_CASE("max_abs and within_limit after a start time", "[metrics]") {
    Eigen::VectorXd t(5), y(5);
    t << 0, 1, 2, 3, 4;
    y << 0.9, -0.4, 0.05, -0.06, 0.02;
    CHECK(*max_abs(t, y).value == 0.9);
    CHECK(*max_abs(t, y, 2.0).value == 0.06);
    CHECK_FALSE(max_abs(t, y, 4.5).defined());
    const double deg3 = 3 * kPi / 180;  // 0.05236
    const LimitCheck ok = within_limit(t, y, deg3, 2.0);
    CHECK(ok.limit == deg3);
    REQUIRE(ok.pass.has_value());
    CHECK_FALSE(*ok.pass);  // 0.06 > 0.0524
    CHECK(*within_limit(t, y, 0.1, 2.0).pass);
    CHECK_FALSE(within_limit(t, y, 0.1, 9.0).pass.has_value());
    expect_throw_field<ValueError>([&] { within_limit(t, y, 0.0); }, "limit");
}

TEST_CASE("step response of a first-order system: rise tau ln 9, settling tau ln 50", "[metrics]") {
    const double tau = 0.2, t_step = 0.5, y0 = 1.0, y_ref = 3.0, dt = 1e-4;
    const Trace r = sample(0.0, dt, 45001, [&](double t) {
        return t < t_step ? y0 : y0 + (y_ref - y0) * (1 - std::exp(-(t - t_step) / tau));
    });
    const StepResponse s = step_response(r.t, r.y, t_step, y0, y_ref);
    REQUIRE(s.rise_time.defined());
    REQUIRE(s.settling_time.defined());
    REQUIRE(s.overshoot_percent.defined());
    REQUIRE(s.offset.defined());
    CHECK(std::abs(*s.rise_time.value - tau * std::log(9.0)) < 1e-6);
    CHECK(std::abs(*s.settling_time.value - tau * std::log(50.0)) < 1e-6);
    // No overshoot: the last samples lie 1e-8 above the final value (the mean of the last 10 %).
    CHECK(*s.overshoot_percent.value < 1e-5);
    CHECK(std::abs(*s.offset.value) < 1e-6);
    CHECK(std::abs(*s.final_value.value - y_ref) < 1e-6);

    // A step down, reaching only 80 % of the way: offset -0.2 of the step (+0.4 here).
    const Trace d = sample(0.0, dt, 45001, [&](double t) {
        return t < t_step ? 3.0 : 3.0 - 0.8 * 2.0 * (1 - std::exp(-(t - t_step) / tau));
    });
    const StepResponse sd = step_response(d.t, d.y, t_step, 3.0, 1.0);
    CHECK(std::abs(*sd.rise_time.value - tau * std::log(9.0)) < 1e-6);
    CHECK(std::abs(*sd.settling_time.value - tau * std::log(50.0)) < 1e-6);
    CHECK(std::abs(*sd.offset.value - 0.4) < 1e-6);
    CHECK(*sd.overshoot_percent.value < 1e-5);
}

TEST_CASE("step response of a second-order system: overshoot exp(-zeta pi / sqrt(1 - zeta^2))", "[metrics]") {
    for (double zeta : {0.2, 0.4, 0.7}) {
        const double wn = 5.0, wd = wn * std::sqrt(1 - zeta * zeta), dt = 1e-4;
        // 20 s: the envelope has decayed to e^(-zeta wn 18) <= 1.5e-8 over the last 10 %.
        const Trace r = sample(0.0, dt, 200001, [&](double t) {
            return 1 - std::exp(-zeta * wn * t) / std::sqrt(1 - zeta * zeta) * std::sin(wd * t + std::acos(zeta));
        });
        const StepResponse s = step_response(r.t, r.y, 0.0, 0.0, 1.0);
        INFO("zeta = " << zeta);
        REQUIRE(s.overshoot_percent.defined());
        const double ov = 100 * std::exp(-zeta * kPi / std::sqrt(1 - zeta * zeta));
        CHECK(std::abs(*s.overshoot_percent.value - ov) < 1e-5);
        CHECK(std::abs(*s.peak_time.value - kPi / wd) <= dt);
        REQUIRE(s.settling_time.defined());
        // Within the envelope bound of the 2 % settling time.
        CHECK(*s.settling_time.value <= -std::log(0.02 * std::sqrt(1 - zeta * zeta)) / (zeta * wn));
        CHECK(*s.settling_time.value > *s.peak_time.value);
        CHECK(std::abs(*s.offset.value) < 1e-6);
    }
}

TEST_CASE("undefined step-response figures carry their reasons", "[metrics]") {
    // Never settles: an undamped oscillation around the reference.
    const Trace osc = sample(0.0, 1e-3, 10001, [](double t) { return 1 - std::cos(3 * t); });
    const StepResponse s = step_response(osc.t, osc.y, 0.0, 0.0, 1.0);
    CHECK_FALSE(s.settling_time.defined());
    CHECK_THAT(s.settling_time.reason, Contains("still outside +-2 %"));
    CHECK_FALSE(s.offset.defined());
    CHECK_THAT(s.offset.reason, Contains("not steady"));

    // Does not move at all.
    const Trace stuck = sample(0.0, 1e-3, 1001, [](double) { return 0.0; });
    const StepResponse st = step_response(stuck.t, stuck.y, 0.0, 0.0, 1.0);
    CHECK_FALSE(st.rise_time.defined());
    CHECK_THAT(st.rise_time.reason, Contains("does not move toward the reference"));
    REQUIRE(st.offset.defined());
    CHECK(*st.offset.value == -1.0);

    const StepResponse late = step_response(stuck.t, stuck.y, 0.9995, 0.0, 1.0);
    CHECK_FALSE(late.final_value.defined());
    CHECK_THAT(late.final_value.reason, Contains("at least 3"));
    expect_throw_field<ValueError>([&] { step_response(stuck.t, stuck.y, 0.0, 1.0, 1.0); }, "y_ref");
}

TEST_CASE("mse and both FitPercent normalizations", "[metrics]") {
    Eigen::VectorXd y(3), yhat(3), flat(3), zero_mean(3);
    y << 1, 2, 3;
    yhat << 1, 2, 4;
    flat << 2, 2, 2;
    zero_mean << -1, 0, 1;
    CHECK(mse(y, flat) == Approx(2.0 / 3.0));
    CHECK(mse(y, yhat) == Approx(1.0 / 3.0));
    CHECK(*fit_percent(y, y).value == Approx(100.0));
    CHECK(*fit_percent(y, flat, FitNormalization::matlab).value == Approx(0.0).margin(1e-12));
    // MATLAB: 1 - ||e|| / ||y - mean y|| = 1 - 1 / sqrt(2).
    CHECK(*fit_percent(y, yhat, FitNormalization::matlab).value == Approx(100 * (1 - 1 / std::sqrt(2.0))));
    // Seed 003 eq. (21): 1 - sqrt(mean e^2) / mean y = 1 - sqrt(1/3) / 2.
    CHECK(*fit_percent(y, yhat, FitNormalization::seed003).value == Approx(100 * (1 - std::sqrt(1.0 / 3.0) / 2)));

    const Metric m = fit_percent(flat, y, FitNormalization::matlab);
    CHECK_FALSE(m.defined());
    CHECK_THAT(m.reason, Contains("constant"));
    const Metric s = fit_percent(zero_mean, y, FitNormalization::seed003);
    CHECK_FALSE(s.defined());
    CHECK_THAT(s.reason, Contains("mean 0"));
    expect_throw_field<DimensionError>([&] { mse(y, Eigen::VectorXd(2)); }, "b");
    expect_throw_field<DimensionError>([&] { fit_percent(y, Eigen::VectorXd(4)); }, "simulated");
}

TEST_CASE("bad inputs name the field", "[metrics]") {
    Eigen::VectorXd t(4), y(4), y3(3), empty(0);
    t << 0, 0.1, 0.2, 0.3;
    y << 1, 0.5, 0.1, 0.0;
    y3 << 1, 2, 3;
    expect_throw_field<DimensionError>([&] { balance_time(t, y3); }, "y");
    expect_throw_field<DimensionError>([&] { balance_time(empty, empty); }, "t");
    expect_throw_field<ValueError>([&] { balance_time(t, y, 0.0); }, "band");
    expect_throw_field<NonFiniteError>([&] { balance_time(t, y, std::nan("")); }, "band");
    expect_throw_field<ValueError>([&] { deviation_index(t, y, 0.0, -1.0); }, "window_s");
    expect_throw_field<ValueError>([&] { deviation_index(t, y, balance_time(t, y), 0.0); }, "window_s");

    Eigen::VectorXd back = t;
    back(2) = 0.1;
    expect_throw_field<ValueError>([&] { balance_time(back, y); }, "t");
    try {
        spreads(back, y, 0.0);
    } catch (const ValueError& e) {
        CHECK_THAT(std::string(e.what()), Contains("strictly increasing"));
    }
    Eigen::VectorXd bad = y;
    bad(1) = std::numeric_limits<double>::infinity();
    expect_throw_field<NonFiniteError>([&] { max_abs(t, bad); }, "y");
    Eigen::VectorXd tnan = t;
    tnan(3) = std::nan("");
    expect_throw_field<NonFiniteError>([&] { step_response(tnan, y, 0.0, 1.0, 0.0); }, "t");
}

TEST_CASE("band_stay of a sinusoid: out of the band 1 - (2/pi) asin(band/A) of the time", "[metrics]") {
    // y = A sin(2 pi t) over 5 whole periods: |y| > b for the fraction 1 - (2/pi) asin(b/A) of
    // each period, in two excursions a period (one each side).
    const double A = 0.2, b = 0.05;
    const Trace tr = sample(0.0, 1e-4, 50001, [&](double t) { return A * std::sin(2 * kPi * t); });
    const BandStay s = band_stay(tr.t, tr.y, b, 0.0);
    const double fraction = 1.0 - 2.0 / kPi * std::asin(b / A);
    REQUIRE(s.time_out_s.defined());
    CHECK(*s.time_out_s.value == Approx(5.0 * fraction).epsilon(1e-6));
    CHECK(*s.longest_out_s.value == Approx(0.5 * fraction).epsilon(1e-6));
    CHECK(s.exits == 10);
    CHECK(*s.first_exit_s.value == Approx(std::asin(b / A) / (2 * kPi)).epsilon(1e-6));
    CHECK(s.in_band_at_end == true);  // sin(10 pi) = 0
    CHECK(s.duration_s == Approx(5.0));
}

TEST_CASE("band_stay: a swing through the band within one sample, a run ending outside, one that never leaves", "[metrics]") {
    // A straight line from +0.2 to -0.2 in one sample of 1 s, band 0.05: out for 0.375 s on
    // each side of the crossing, inside for the 0.25 s between (linear interpolation).
    const Eigen::Vector3d t(0.0, 1.0, 2.0), y(0.2, -0.2, -0.2);
    const BandStay through = band_stay(t, y, 0.05, 0.0);
    CHECK(*through.time_out_s.value == Approx(2.0 - 0.25));
    CHECK(*through.longest_out_s.value == Approx(1.375));
    CHECK(through.exits == 2);
    CHECK(*through.first_exit_s.value == 0.0);
    CHECK(through.in_band_at_end == false);
    // From t_from inside a sample interval: y interpolated there.
    const Eigen::Vector3d t2(0.0, 1.0, 2.0), y2(0.0, 0.1, 0.1);  // crosses 0.05 at t = 0.5
    const BandStay late = band_stay(t2, y2, 0.05, 0.25);
    CHECK(*late.first_exit_s.value == Approx(0.5));
    CHECK(*late.time_out_s.value == Approx(1.5));
    CHECK(late.duration_s == Approx(1.75));
    const Trace calm = sample(0.0, 0.01, 101, [](double t) { return 0.01 * std::cos(t); });
    const BandStay in = band_stay(calm.t, calm.y, 0.05, 0.3);
    CHECK(*in.time_out_s.value == 0.0);
    CHECK(in.exits == 0);
    CHECK_FALSE(in.first_exit_s.defined());
    CHECK_THAT(in.first_exit_s.reason, Contains("never left"));
    CHECK_FALSE(band_stay(calm.t, calm.y, 0.05, 5.0).time_out_s.defined());  // after the last sample
    expect_throw_field<ValueError>([&] { band_stay(calm.t, calm.y, 0.0, 0.0); }, "band");
}
