// The loop transfer, Bode diagram and margins against closed forms worked out by hand.
#include <catch2/catch.hpp>

#include <cmath>

#include "core/control/errors.hpp"
#include "core/control/frequency.hpp"
#include "support/seed_values.hpp"

using namespace fulcrum::core;
using fulcrum::test::mat;
using fulcrum::test::scalar;

namespace {

constexpr double kFreqTestPi = 3.14159265358979323846;
double freq_test_deg(double rad) { return rad * 180.0 / kFreqTestPi; }

// x''' + 3x'' + 3x' + x = u with K = [k 0 0]: L(s) = k / (s + 1)^3.
// Phase crossover where 3 atan(w) = 180 deg: w = sqrt(3), |L| = k / 8, so g = 8 / k.
// Gain crossover where (1 + w^2)^(3/2) = k: w = sqrt(k^(2/3) - 1), PM = 180 - 3 atan(w) deg.
struct TripleLag {
    Eigen::MatrixXd A = mat({{0, 1, 0}, {0, 0, 1}, {-1, -3, -3}});
    Eigen::MatrixXd B = mat({{0}, {0}, {1}});
    Eigen::MatrixXd K;
    explicit TripleLag(double k) : K(mat({{k, 0, 0}})) {}
};

}  // namespace

TEST_CASE("loop_transfer of the triple lag is k / (s + 1)^3", "[frequency]") {
    const TripleLag p(2.0);
    for (double w : {0.1, 1.0, 3.0, 40.0}) {
        const std::complex<double> s(0.0, w);
        const std::complex<double> want = 2.0 / ((s + 1.0) * (s + 1.0) * (s + 1.0));
        const auto L = loop_transfer(p.A, p.B, p.K, s);
        CHECK(std::abs(L(0, 0) - want) <= 1e-13 * std::abs(want));
    }
}

TEST_CASE("margins of the triple lag k / (s + 1)^3 are 8 / k and 180 - 3 atan(w_gc)", "[frequency]") {
    for (double k : {2.0, 4.0, 6.0}) {
        const TripleLag p(k);
        const Margins m = loop_margins(p.A, p.B, p.K);
        CHECK(std::abs(m.gain_margin - 8.0 / k) <= 1e-9 * (8.0 / k));
        CHECK(std::abs(m.gain_margin_db - 20.0 * std::log10(8.0 / k)) <= 1e-8);
        CHECK(std::abs(m.phase_crossover_rad_s - std::sqrt(3.0)) <= 1e-9);
        const double w_gc = std::sqrt(std::pow(k, 2.0 / 3.0) - 1.0);
        CHECK(std::abs(m.gain_crossover_rad_s - w_gc) <= 1e-9);
        CHECK(std::abs(m.phase_margin_deg - (180.0 - 3.0 * freq_test_deg(std::atan(w_gc)))) <= 1e-7);
        CHECK(m.closed_loop_stable == (k < 8.0));
        REQUIRE(m.phase_crossings.size() == 1);
        REQUIRE(m.gain_crossings.size() == 1);
    }
}

TEST_CASE("a triple lag past its gain margin has a gain margin below 1 and a negative phase margin", "[frequency]") {
    const TripleLag p(16.0);  // (s + 1)^3 + 16: unstable
    const Margins m = loop_margins(p.A, p.B, p.K);
    CHECK(std::abs(m.gain_margin - 0.5) <= 1e-9);
    CHECK(m.gain_margin_db < 0.0);
    CHECK(m.phase_margin_deg < 0.0);
    CHECK_FALSE(m.closed_loop_stable);
}

TEST_CASE("the double integrator under PD feedback has no phase crossover and PM = atan(k2 w / k1)", "[frequency]") {
    // L(s) = (k2 s + k1) / s^2: Im L = -k2 / w never 0; |L| = 1 at w^2 = (k2^2 + sqrt(k2^4 + 4 k1^2)) / 2.
    const double k1 = 4.0, k2 = 1.5;
    const Margins m = loop_margins(mat({{0, 1}, {0, 0}}), mat({{0}, {1}}), mat({{k1, k2}}));
    CHECK(std::isinf(m.gain_margin));
    CHECK(std::isnan(m.phase_crossover_rad_s));
    const double w = std::sqrt((k2 * k2 + std::sqrt(std::pow(k2, 4) + 4 * k1 * k1)) / 2.0);
    CHECK(std::abs(m.gain_crossover_rad_s - w) <= 1e-9 * w);
    CHECK(std::abs(m.phase_margin_deg - freq_test_deg(std::atan(k2 * w / k1))) <= 1e-7);
    CHECK(m.closed_loop_stable);
}

TEST_CASE("margins of a discrete first-order loop K b / (z - a)", "[frequency]") {
    // Phase crossover at z = -1 (w = pi / Ts): L = K b / (-1 - a), g = (1 + a) / (K b).
    // |L| = 1 where |e^(j theta) - a| = K b: cos theta = (1 + a^2 - (K b)^2) / (2 a).
    const double a = 0.9, b = 1.0, k = 0.5, Ts = 0.1;
    const Margins m = loop_margins(scalar(a), scalar(b), scalar(k), Ts);
    CHECK(std::abs(m.gain_margin - (1.0 + a) / (k * b)) <= 1e-9);
    CHECK(std::abs(m.phase_crossover_rad_s - kFreqTestPi / Ts) <= 1e-9);
    const double theta = std::acos((1.0 + a * a - k * k * b * b) / (2.0 * a));
    CHECK(std::abs(m.gain_crossover_rad_s - theta / Ts) <= 1e-8);
    const std::complex<double> z = std::polar(1.0, theta);
    CHECK(std::abs(m.phase_margin_deg - (180.0 - freq_test_deg(std::arg(z - a)))) <= 1e-7);
    CHECK(m.closed_loop_stable);
}

TEST_CASE("margins of a fast-sampled discrete triple lag k / (z - a)^3, crossings bunched near z = 1", "[frequency]") {
    // |L| = 1 where |e^(j theta) - a| = k^(1/3); L = -|L| where arg(e^(j theta) - a) = 60 deg,
    // i.e. e^(j theta) = a + r e^(j pi/3) with r^2 + a r + a^2 - 1 = 0; g = r^3 / k.
    // The polynomial roots alone lose these (Octave's margin reports no gain crossover on such
    // loops); the grid finds them.
    const double a = 0.99, c = 0.015, k = c * c * c, Ts = 1e-3;
    const Eigen::MatrixXd A = mat({{0, 1, 0}, {0, 0, 1}, {a * a * a, -3 * a * a, 3 * a}});
    const Margins m = loop_margins(A, mat({{0}, {0}, {1}}), mat({{k, 0, 0}}), Ts);
    const double r = (-a + std::sqrt(4.0 - 3.0 * a * a)) / 2.0;
    const double theta_pc = std::atan2(r * std::sin(kFreqTestPi / 3), a + r / 2);
    CHECK(std::abs(m.gain_margin - r * r * r / k) <= 1e-6 * (r * r * r / k));
    CHECK(std::abs(m.phase_crossover_rad_s - theta_pc / Ts) <= 1e-6 * theta_pc / Ts);
    const double theta_gc = std::acos((1.0 + a * a - c * c) / (2.0 * a));
    CHECK(std::abs(m.gain_crossover_rad_s - theta_gc / Ts) <= 1e-6 * theta_gc / Ts);
    const double pm = 180.0 - 3.0 * freq_test_deg(std::arg(std::polar(1.0, theta_gc) - a));
    CHECK(std::abs(m.phase_margin_deg - pm) <= 1e-5);
}

TEST_CASE("the Bode diagram of the triple lag: 20 log10(k / (1 + w^2)^1.5) and -3 atan(w), unwrapped", "[frequency]") {
    const TripleLag p(2.0);
    const Eigen::VectorXd w = loop_frequency_grid(p.A, p.B, p.K);
    // Poles at 1 (open loop) and |s| 1.3 .. 2.26 (closed loop): a decade either side.
    CHECK(std::abs(w(0) - 0.1) <= 1e-12);
    CHECK(std::abs(w(w.size() - 1) - 100.0) <= 1e-9);
    const Bode b = loop_bode(p.A, p.B, p.K, w);
    for (Eigen::Index i = 0; i < w.size(); ++i) {
        CHECK(std::abs(b.magnitude_db(i) - 20.0 * std::log10(2.0 / std::pow(1.0 + w(i) * w(i), 1.5))) <= 1e-9);
        CHECK(std::abs(b.phase_deg(i) + 3.0 * freq_test_deg(std::atan(w(i)))) <= 1e-8);  // reaches -270, not +90
    }
}

TEST_CASE("a discrete grid ends at the Nyquist frequency", "[frequency]") {
    const Eigen::VectorXd w = loop_frequency_grid(scalar(0.9), scalar(1.0), scalar(0.5), 0.1);
    CHECK(w(w.size() - 1) == kFreqTestPi / 0.1);
    const Bode b = loop_bode(scalar(0.9), scalar(1.0), scalar(0.5), w, 0.1);
    const std::complex<double> L_nyq = 0.5 / (-1.0 - 0.9);
    CHECK(std::abs(b.L(w.size() - 1) - L_nyq) <= 1e-12);
    Eigen::VectorXd above(1);
    above << 40.0;
    CHECK_THROWS_AS(loop_bode(scalar(0.9), scalar(1.0), scalar(0.5), above, 0.1), ValueError);
}

TEST_CASE("frequency errors name the field", "[frequency]") {
    const TripleLag p(2.0);
    try {
        loop_margins(p.A, p.B, mat({{1, 2}}));
        FAIL("no error");
    } catch (const DimensionError& e) {
        CHECK(e.field() == "K");
    }
    try {
        loop_margins(mat({{0, 1}, {0, 0}}), mat({{1, 0}, {0, 1}}), mat({{1, 0}, {0, 1}}));
        FAIL("no error");
    } catch (const ValueError& e) {
        CHECK(e.field() == "K");
        CHECK(std::string(e.what()).find("one input") != std::string::npos);
    }
    try {
        loop_transfer(p.A, p.B, p.K, std::complex<double>(-1.0, 0.0));  // a pole of L
        FAIL("no error");
    } catch (const ValueError& e) {
        CHECK(e.field() == "frequency");
    }
    CHECK_THROWS_AS(loop_margins(p.A, p.B, p.K, -1.0), ValueError);
}
