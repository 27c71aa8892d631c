#include <catch2/catch.hpp>

#include <cmath>
#include <complex>
#include <vector>

#include "core/control/errors.hpp"
#include "core/control/filters.hpp"
#include "support/seed_values.hpp"

using namespace fulcrum::core;
using Catch::Matchers::Contains;

namespace {

using cd = std::complex<double>;

// Continuous H(s) = w s/(s + w).
cd H(double w, cd s) { return w * s / (s + w); }

// Discrete transfer function of the 1-state model at z.
cd Hd(const StateSpace& d, cd z) { return d.D(0, 0) + d.C(0, 0) * d.B(0, 0) / (z - d.A(0, 0)); }

// Steady-state complex gain of the filter at w0: feed sin(w0 t), drop the transient, and fit
// v = g_re sin(w0 t) + g_im cos(w0 t) by least squares, so v ~ Im(G e^(j w0 t)) with G = g_re + j g_im.
cd measured_gain(DerivativeFilter& f, double w0, int settle, int keep) {
    const double T = f.sample_time_s();
    for (int k = 0; k < settle; ++k) f.update(std::sin(w0 * k * T));
    Eigen::MatrixXd R(keep, 2);
    Eigen::VectorXd v(keep);
    for (int j = 0; j < keep; ++j) {
        const double t = (settle + j) * T;
        v(j) = f.update(std::sin(w0 * t));
        R(j, 0) = std::sin(w0 * t);
        R(j, 1) = std::cos(w0 * t);
    }
    const Eigen::Vector2d g = R.colPivHouseholderQr().solve(v);
    return {g(0), g(1)};
}

}  // namespace

TEST_CASE("Tustin derivative filter is w s/(s + w) at s = (2/T)(z - 1)/(z + 1)", "[filters]") {
    const double w = 50.0, T = 0.002;
    const StateSpace d = derivative_filter_model(w, T);
    CHECK(d.Ts == T);
    REQUIRE(d.n() == 1);
    for (cd z : {cd(0.3, 0.4), cd(-0.7, 0.2), cd(1.5, -0.5)}) {
        const cd s = (2.0 / T) * (z - 1.0) / (z + 1.0);
        CHECK(std::abs(Hd(d, z) - H(w, s)) <= 1e-12 * std::abs(H(w, s)));
    }
    // Its difference equation, written out by hand from the transfer function:
    //   (2/T + w) v[k] + (w - 2/T) v[k-1] = (2w/T) (y[k] - y[k-1]).
    DerivativeFilter f(w, T);
    double y_prev = 0.0, v_prev = 0.0;
    for (int k = 0; k < 300; ++k) {
        const double y = std::sin(0.37 * k) + 0.01 * k * k;
        const double v = ((2 * w / T) * (y - y_prev) - (w - 2 / T) * v_prev) / (2 / T + w);
        const double got = f.update(y);
        CHECK(got == Approx(v).epsilon(1e-11).margin(1e-9));
        y_prev = y;
        v_prev = v;
    }
}

TEST_CASE("derivative filter of a ramp settles on its slope", "[filters]") {
    const double w = 50.0, T = 0.001, a = 3.7;
    const int N = 2000;  // 2 s = 100 time constants
    SECTION("tustin and foh: exactly a") {
        for (C2dMethod m : {C2dMethod::tustin, C2dMethod::foh}) {
            DerivativeFilter f(w, T, m);
            double v = 0.0;
            for (int k = 0; k < N; ++k) v = f.update(a * k * T);
            INFO(to_string(m));
            CHECK(v == Approx(a).epsilon(1e-10));
        }
    }
    SECTION("zoh: a w T/(1 - e^(-w T)), the staircase's half-sample lead") {
        // Hd(z) = w (z - 1)/(z - e^(-wT)) for the step-invariant equivalent.
        DerivativeFilter f(w, T, C2dMethod::zoh);
        double v = 0.0;
        for (int k = 0; k < N; ++k) v = f.update(a * k * T);
        CHECK(v == Approx(a * w * T / -std::expm1(-w * T)).epsilon(1e-10));
        CHECK(std::abs(v - a) > 1e-3 * a);
    }
}

TEST_CASE("derivative filter gain at a sinusoid is H at the Tustin-warped frequency", "[filters]") {
    const double w = 50.0, T = 0.002;
    for (double w0 : {10.0, 50.0, 120.0, 400.0}) {
        DerivativeFilter f(w, T);
        const cd G = measured_gain(f, w0, 5000, 5000);
        // Tustin maps z = e^(j w0 T) to s = j (2/T) tan(w0 T/2): the match there is exact.
        const double wa = (2.0 / T) * std::tan(w0 * T / 2.0);
        const cd Hw = H(w, cd(0.0, wa));
        INFO("w0 = " << w0 << ": measured " << G << ", H(j wa) " << Hw << ", H(j w0) " << H(w, cd(0.0, w0)));
        CHECK(std::abs(G - Hw) <= 1e-9 * std::abs(Hw));
        // Against the unwarped H(j w0) the error is the warping's: wa - w0 ~ w0^3 T^2/12, and
        // d ln|H|/d ln w = w^2/(w^2 + w0^2), so |G|/|H(j w0)| - 1 ~ w^2/(w^2 + w0^2) (w0 T)^2/12.
        const double H0 = std::abs(H(w, cd(0.0, w0)));
        const double expected = w * w / (w * w + w0 * w0) * (w0 * T) * (w0 * T) / 12.0;
        CHECK(std::abs(std::abs(G) / H0 - 1.0) <= 1.5 * expected + 1e-12);
    }
}

TEST_CASE("derivative filter reset starts at rest on y0", "[filters]") {
    const double w = 50.0, T = 0.001, y0 = 1234.5678;
    DerivativeFilter f(w, T);
    CHECK(f.cutoff_rad_s() == w);
    CHECK(f.sample_time_s() == T);
    // Fresh: at rest on 0.
    CHECK(f.update(0.0) == 0.0);
    // Some history, then reset: the next samples of y0 give exactly 0.
    for (int k = 0; k < 50; ++k) f.update(std::sin(0.1 * k));
    f.reset(y0);
    for (int k = 0; k < 5; ++k) CHECK(f.update(y0) == 0.0);
    // And after reset the filter forgets its history: same output as a fresh filter on y - y0.
    DerivativeFilter g(w, T);
    f.reset(y0);
    for (int k = 0; k < 200; ++k) {
        const double d = 0.5 * std::sin(0.05 * k) + 0.002 * k;
        CHECK(f.update(y0 + d) == Approx(g.update(d)).epsilon(1e-9).margin(1e-9));
    }
    // Without the reset a jump to y0 is a large transient: the reset matters.
    DerivativeFilter h(w, T);
    CHECK(std::abs(h.update(y0)) > 1e3);
}

TEST_CASE("derivative filter rejects w <= 0", "[filters]") {
    for (double w : {0.0, -50.0, std::nan("")}) {
        try {
            DerivativeFilter f(w, 0.001);
            FAIL("no exception for w = " << w);
        } catch (const ValueError& e) {
            CHECK(e.field() == "w_rad_s");
            CHECK_THAT(e.what(), Contains("> 0"));
        }
        CHECK_THROWS_AS(derivative_filter_model(w, 0.001), ValueError);
    }
}

TEST_CASE("derivative filter rejects Ts <= 0", "[filters]") {
    try {
        DerivativeFilter f(50.0, 0.0);
        FAIL("no exception");
    } catch (const ValueError& e) {
        CHECK(e.field() == "Ts");
        CHECK_THAT(e.what(), Contains("> 0"));
    }
}

TEST_CASE("derivative filter rejects a non-finite sample and keeps its state", "[filters]") {
    DerivativeFilter f(50.0, 0.001), g(50.0, 0.001);
    f.update(1.0);
    g.update(1.0);
    try {
        f.update(std::nan(""));
        FAIL("no exception");
    } catch (const NonFiniteError& e) {
        CHECK(e.field() == "y");
    }
    CHECK(f.update(2.0) == g.update(2.0));
}
