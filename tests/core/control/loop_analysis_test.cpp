// Root locus, damping and the linear closed-loop preview against closed forms worked out by
// hand, and seed 000's SFC2 start against the figure (264 V).
#include <catch2/catch.hpp>

#include <cmath>

#include "core/control/errors.hpp"
#include "core/control/frequency.hpp"
#include "core/control/loop_analysis.hpp"
#include "support/seed_values.hpp"

using namespace fulcrum::core;
using fulcrum::test::mat;
using fulcrum::test::scalar;
using fulcrum::test::pole_set_rel_error;

namespace {

using cd = std::complex<double>;
constexpr double kLocusTestPi = 3.14159265358979323846;

}  // namespace

TEST_CASE("the root locus of k / (s + 1)^3 crosses the imaginary axis at k = 4, s = +-j sqrt(3)", "[loop_analysis]") {
    // eig(A - k B K) are the roots of (s + 1)^3 + 2 k: s = -1 + (2k)^(1/3) e^(j (pi + 2 pi m) / 3).
    const Eigen::MatrixXd A = mat({{0, 1, 0}, {0, 0, 1}, {-1, -3, -3}}), B = mat({{0}, {0}, {1}}), K = mat({{2, 0, 0}});
    const RootLocus r = root_locus(A, B, K, 0.0, 10.0);
    REQUIRE(r.k(r.design_index) == 1.0);
    CHECK(r.k(0) == 0.0);
    CHECK(r.k(r.k.size() - 1) == 10.0);
    for (Eigen::Index i = 0; i < r.k.size(); i += 7) {
        const double c = std::cbrt(2.0 * r.k(i));
        Eigen::VectorXcd want(3);
        for (int m = 0; m < 3; ++m) want(m) = -1.0 + c * std::polar(1.0, (kLocusTestPi + 2.0 * kLocusTestPi * m) / 3.0);
        // A triple pole at k = 0 is found only to about eps^(1/3).
        CHECK(pole_set_rel_error(r.poles.row(i).transpose(), want) <= (i == 0 ? 1e-4 : 1e-8));
    }
    // Dense about k = 1: the next scales within 1e-3.
    CHECK(r.k(r.design_index + 1) - 1.0 <= 1.001e-3);
    CHECK(1.0 - r.k(r.design_index - 1) <= 1.001e-3);
    REQUIRE(r.boundary_crossings.size() == 1);
    CHECK(std::abs(r.boundary_crossings[0].first - 4.0) <= 1e-9);
    CHECK(std::abs(std::abs(r.boundary_crossings[0].second.imag()) - std::sqrt(3.0)) <= 1e-6);
    // The same k as the gain margin (independently, from the frequency response).
    CHECK(std::abs(loop_margins(A, B, K).gain_margin - r.boundary_crossings[0].first) <= 1e-8);
    // Branches followed: each pole moves along its own ray by (2k)^(1/3) - (2k')^(1/3) between
    // neighbouring scales, no more (a pole taken from another branch would jump across).
    for (Eigen::Index i = 1; i < r.k.size(); ++i) {
        const double moved = std::cbrt(2.0 * r.k(i)) - std::cbrt(2.0 * r.k(i - 1));
        CHECK((r.poles.row(i) - r.poles.row(i - 1)).cwiseAbs().maxCoeff() <= moved + (i == 1 ? 1e-4 : 1e-8));
    }
}

TEST_CASE("a discrete locus x[k+1] = (a - k b K) x crosses the unit circle at z = -1", "[loop_analysis]") {
    const RootLocus r = root_locus(scalar(0.9), scalar(1.0), scalar(0.5), 0.1, 10.0);
    REQUIRE(r.boundary_crossings.size() == 1);
    CHECK(std::abs(r.boundary_crossings[0].first - 3.8) <= 1e-9);  // 0.9 - 0.5 k = -1
    CHECK(std::abs(r.boundary_crossings[0].second - cd(-1.0, 0.0)) <= 1e-8);
    CHECK(std::abs(r.poles(r.design_index, 0) - cd(0.4, 0.0)) <= 1e-15);
}

TEST_CASE("damp of a known pole pair gives zeta and w_n back, continuous and discrete", "[loop_analysis]") {
    const double zeta = 0.3, wn = 5.0, Ts = 0.01;
    const cd s(-zeta * wn, wn * std::sqrt(1.0 - zeta * zeta));
    Eigen::VectorXcd p(4);
    p << s, std::conj(s), cd(2.0, 0.0), cd(0.0, 0.0);
    const auto d = damp(p);
    REQUIRE(d.size() == 4);
    for (int i = 0; i < 2; ++i) {
        CHECK(std::abs(d[i].damping_ratio - zeta) <= 1e-14);
        CHECK(std::abs(d[i].natural_frequency_rad_s - wn) <= 1e-14);
        CHECK(std::abs(d[i].time_constant_s - 1.0 / (zeta * wn)) <= 1e-13);
    }
    CHECK(d[2].damping_ratio == -1.0);  // an unstable real pole
    CHECK(d[2].natural_frequency_rad_s == 2.0);
    CHECK(d[2].time_constant_s == -0.5);
    CHECK(d[3].damping_ratio == -1.0);  // s = 0, as MATLAB's damp
    CHECK(d[3].natural_frequency_rad_s == 0.0);

    Eigen::VectorXcd z(3);
    z << std::exp(s * Ts), std::exp(std::conj(s) * Ts), cd(0.0, 0.0);
    const auto dz = damp(z, Ts);
    for (int i = 0; i < 2; ++i) {
        CHECK(std::abs(dz[i].damping_ratio - zeta) <= 1e-12);
        CHECK(std::abs(dz[i].natural_frequency_rad_s - wn) <= 1e-11);
    }
    CHECK(std::isinf(dz[2].natural_frequency_rad_s));
    CHECK(dz[2].damping_ratio == 1.0);
    CHECK_THROWS_AS(damp(z, -1.0), ValueError);
}

TEST_CASE("the preview of x' = -2 x: e^(-2t), t_b = ln(20) / 2, the peak input at t = 0", "[loop_analysis]") {
    // A = 1, B = 1, K = 3: x' = -2 x, u = -3 x.
    Eigen::VectorXd x0(1);
    x0 << 1.0;
    const auto p = closed_loop_initial(scalar(1.0), scalar(1.0), scalar(3.0), x0, 3.0, 1e-3, 0.0, 0, 0.05, 2.0);
    REQUIRE(p.t.size() == 3001);
    for (Eigen::Index i = 0; i < p.t.size(); i += 100) {
        CHECK(std::abs(p.x(i, 0) - std::exp(-2.0 * p.t(i))) <= 1e-12);
        CHECK(std::abs(p.u(i, 0) + 3.0 * std::exp(-2.0 * p.t(i))) <= 1e-11);
    }
    REQUIRE(p.figures.balance_time_s);
    CHECK(std::abs(*p.figures.balance_time_s - std::ceil(std::log(20.0) / 2.0 / 1e-3) * 1e-3) <= 1e-12);
    REQUIRE(p.figures.overshoot_percent);
    CHECK(*p.figures.overshoot_percent == 0.0);
    CHECK(std::abs(p.figures.peak_abs_u_v - 3.0) <= 1e-15);
    CHECK(p.figures.peak_u_time_s == 0.0);
    CHECK(p.figures.exceeds_saturation);
}

TEST_CASE("the preview's overshoot of a second-order loop is 100 exp(-zeta pi / sqrt(1 - zeta^2))", "[loop_analysis]") {
    // Double integrator with K = [w_n^2, 2 zeta w_n], from x = [1, 0]: the first swing past zero
    // is at t = pi / w_d, of depth exp(-zeta w_n pi / w_d).
    const double zeta = 0.5, wn = 2.0;
    Eigen::VectorXd x0(2);
    x0 << 1.0, 0.0;
    const auto p = closed_loop_initial(mat({{0, 1}, {0, 0}}), mat({{0}, {1}}), mat({{wn * wn, 2 * zeta * wn}}), x0, 10.0,
                                       1e-4);
    REQUIRE(p.figures.overshoot_percent);
    CHECK(std::abs(*p.figures.overshoot_percent - 100.0 * std::exp(-zeta * kLocusTestPi / std::sqrt(1 - zeta * zeta))) <= 1e-5);
    CHECK_FALSE(p.figures.saturation_v);
    CHECK_FALSE(p.figures.exceeds_saturation);
}

TEST_CASE("a discrete preview steps at Ts: x[k] = 0.5^k, t_b at k = 5", "[loop_analysis]") {
    Eigen::VectorXd x0(1);
    x0 << 1.0;
    const auto p = closed_loop_initial(scalar(0.9), scalar(1.0), scalar(0.4), x0, 1.0, 0.0, 0.1);
    REQUIRE(p.t.size() == 11);
    CHECK(std::abs(p.x(3, 0) - 0.125) <= 1e-15);
    REQUIRE(p.figures.balance_time_s);
    CHECK(std::abs(*p.figures.balance_time_s - 0.5) <= 1e-12);  // 0.5^5 = 0.031 <= 0.05 < 0.5^4
}

TEST_CASE("a step on the reference of x' = x + u with K = 3: x = 1.5 (1 - e^(-2t)), u = -3 (x - 1)", "[loop_analysis]") {
    const auto p = closed_loop_step(scalar(1.0), scalar(1.0), scalar(3.0), 4.0, 1e-3, 0.0, 0, 1.0, 6.0);
    for (Eigen::Index i = 0; i < p.t.size(); i += 250) {
        CHECK(std::abs(p.x(i, 0) - 1.5 * (1.0 - std::exp(-2.0 * p.t(i)))) <= 1e-12);
        CHECK(std::abs(p.u(i, 0) + 3.0 * (p.x(i, 0) - 1.0)) <= 1e-12);
    }
    CHECK(std::abs(p.figures.steady_state - 1.5) <= 1e-14);
    REQUIRE(p.figures.overshoot_percent);
    CHECK(*p.figures.overshoot_percent == 0.0);
    REQUIRE(p.figures.settling_time_s);
    CHECK(std::abs(*p.figures.settling_time_s - std::log(50.0) / 2.0) <= 1.5e-3);
    CHECK(std::abs(p.figures.peak_abs_u_v - 3.0) <= 1e-15);
    CHECK_FALSE(p.figures.exceeds_saturation);
}

TEST_CASE("seed 000's SFC2 from the seed start needs |K x0| = 264 V in the linear loop", "[loop_analysis]") {
    const auto& s = fulcrum::test::seed_values()["seesaw"];
    const Eigen::MatrixXd A = fulcrum::test::to_matrix(s["A"]), B = fulcrum::test::to_matrix(s["B"]);
    const Eigen::MatrixXd K = fulcrum::test::to_matrix(s["place"][1]["K"]);
    REQUIRE(s["place"][1]["name"] == "SFC2");
    Eigen::VectorXd x0(4);
    for (int i = 0; i < 4; ++i) x0(i) = s["initial_state"][i].get<double>();
    const auto p = closed_loop_initial(A, B, K, x0, 5.0, 1e-3, 0.0, 1, 0.05, 6.0);
    // The figure (about 264 V), and the hand product K x0 at t = 0 (the start is at rest).
    CHECK(std::abs(p.figures.peak_abs_u_v - 264.0) < 0.5);
    CHECK(std::abs(p.figures.peak_abs_u_v - std::abs((K * x0)(0))) <= 1e-9);
    CHECK(p.figures.peak_u_time_s == 0.0);
    CHECK(p.figures.exceeds_saturation);
    REQUIRE(p.figures.balance_time_s);
    // The closed-loop poles -7, -9, -10, -11 (Table 3): the slowest decays as e^(-7t), so the
    // free response is within the band well before 1 s.
    CHECK(*p.figures.balance_time_s < 1.0);
}

TEST_CASE("loop analysis errors name the field", "[loop_analysis]") {
    Eigen::VectorXd x0(2);
    x0 << 1.0, 0.0;
    const Eigen::MatrixXd A = mat({{0, 1}, {0, 0}}), B = mat({{0}, {1}}), K = mat({{1, 1}});
    auto field_of = [](auto&& f) {
        try {
            f();
        } catch (const Error& e) {
            return e.field();
        }
        return std::string("no error");
    };
    CHECK(field_of([&] { root_locus(A, B, K, 0.0, 0.5); }) == "k_max");
    CHECK(field_of([&] { root_locus(A, B, mat({{1}})); }) == "K");
    CHECK(field_of([&] { closed_loop_initial(A, B, K, Eigen::VectorXd::Zero(3), 1.0, 1e-3); }) == "x0");
    CHECK(field_of([&] { closed_loop_initial(A, B, K, x0, -1.0, 1e-3); }) == "duration_s");
    CHECK(field_of([&] { closed_loop_initial(A, B, K, x0, 1.0, 0.0); }) == "dt_s");
    CHECK(field_of([&] { closed_loop_initial(A, B, K, x0, 1.0, 1e-3, 0.0, 2); }) == "balanced_state");
    CHECK(field_of([&] { closed_loop_initial(A, B, K, x0, 1.0, 1e-3, 0.0, 0, 0.05, -6.0); }) == "saturation_v");
    CHECK(field_of([&] { closed_loop_step(A, B, K, 1.0, 1e-3, 0.0, 5); }) == "ref_state");
    CHECK(field_of([&] { closed_loop_step(A, B, K, 1.0, 1e-3, 0.0, 0, 0.0); }) == "reference");
}
