#include <catch2/catch.hpp>

#include <cmath>
#include <complex>
#include <string>

#include "core/control/discretize.hpp"
#include "core/control/errors.hpp"
#include "core/control/response.hpp"
#include "support/seed_values.hpp"

using namespace fulcrum::core;
using fulcrum::test::random_matrix;
using fulcrum::test::rel_error;
using fulcrum::test::seed_values;
using fulcrum::test::to_matrix;
using Catch::Matchers::Contains;

namespace {

using Mat = Eigen::MatrixXd;
using cd = std::complex<double>;

using fulcrum::test::scalar;

// G(s) = C (sI - A)^-1 B + D at a complex point (s for a continuous model, z for a discrete one).
Eigen::MatrixXcd freq(const StateSpace& sys, cd s) {
    const Eigen::Index n = sys.n();
    const Eigen::MatrixXcd M = s * Eigen::MatrixXcd::Identity(n, n) - sys.A.cast<cd>();
    return sys.C.cast<cd>() * M.partialPivLu().solve(sys.B.cast<cd>()) + sys.D.cast<cd>();
}

double crel(const Eigen::MatrixXcd& a, const Eigen::MatrixXcd& b) {
    return (a - b).cwiseAbs().maxCoeff() / b.cwiseAbs().maxCoeff();
}

// Random stable model: A = R - (max Re eig(R) + margin) I.
StateSpace random_stable(Eigen::Index n, Eigen::Index m, Eigen::Index p, unsigned seed, double margin = 0.5) {
    Mat A = random_matrix(n, n, seed);
    const double shift = A.eigenvalues().real().maxCoeff() + margin;
    A -= shift * Mat::Identity(n, n);
    return StateSpace(A, random_matrix(n, m, seed + 1), random_matrix(p, n, seed + 2),
                      random_matrix(p, m, seed + 3));
}

// Classic RK4 on dx/dt = A x + B u(t), u linear between the samples (first-order hold),
// `sub` substeps per sample interval. Independent of the matrix exponential.
Mat rk4_foh(const StateSpace& sys, const Mat& u, double T, const Eigen::VectorXd& x0, int sub) {
    const Eigen::Index N = u.rows();
    Mat X(N, sys.n());
    Eigen::VectorXd x = x0;
    X.row(0) = x.transpose();
    const double h = T / sub;
    for (Eigen::Index k = 0; k + 1 < N; ++k) {
        const Eigen::VectorXd u0 = u.row(k).transpose(), u1 = u.row(k + 1).transpose();
        auto uin = [&](double s) -> Eigen::VectorXd { return u0 + (u1 - u0) * (s / T); };
        auto f = [&](const Eigen::VectorXd& xx, double s) -> Eigen::VectorXd {
            return sys.A * xx + sys.B * uin(s);
        };
        for (int j = 0; j < sub; ++j) {
            const double s = j * h;
            const Eigen::VectorXd k1 = f(x, s);
            const Eigen::VectorXd k2 = f(x + 0.5 * h * k1, s + 0.5 * h);
            const Eigen::VectorXd k3 = f(x + 0.5 * h * k2, s + 0.5 * h);
            const Eigen::VectorXd k4 = f(x + h * k3, s + h);
            x += (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        }
        X.row(k + 1) = x.transpose();
    }
    return X;
}

}  // namespace

// ---------------------------------------------------------------- ZOH

TEST_CASE("furuta ZOH at Ts = 1 ms reproduces GNU Octave's c2d", "[discretize]") {
    const auto& s = seed_values()["furuta"];
    const StateSpace sys(to_matrix(s["A"]), to_matrix(s["B"]));
    const StateSpace d = c2d(sys, 0.001);
    const Mat Ad = to_matrix(s["c2d_zoh_Ts_0.001"]["Ad"]);
    const Mat Bd = to_matrix(s["c2d_zoh_Ts_0.001"]["Bd"]);
    const double eA = rel_error(d.A, Ad), eB = rel_error(d.B, Bd);
    INFO("rel error Ad " << eA << ", Bd " << eB);
    CHECK(eA < 1e-6);
    CHECK(eB < 1e-6);
    // The seed is printed to 12 significant digits; the agreement is at that level.
    CHECK(eA < 1e-11);
    CHECK(eB < 1e-11);
    // Entry by entry too (rel_error scales by the largest entry, which hides the small ones).
    double worst = 0.0;
    for (Eigen::Index i = 0; i < Ad.rows(); ++i)
        for (Eigen::Index j = 0; j < Ad.cols(); ++j)
            if (Ad(i, j) != 0.0) worst = std::max(worst, std::abs(d.A(i, j) - Ad(i, j)) / std::abs(Ad(i, j)));
            else CHECK(std::abs(d.A(i, j)) < 1e-15);
    for (Eigen::Index i = 0; i < Bd.rows(); ++i)
        worst = std::max(worst, std::abs(d.B(i, 0) - Bd(i, 0)) / std::abs(Bd(i, 0)));
    INFO("worst entrywise rel error " << worst);
    CHECK(worst < 1e-9);
    CHECK(d.Ts == 0.001);
    CHECK(d.C == sys.C);
    CHECK(d.D == sys.D);
}

TEST_CASE("ZOH of x' = a x + b u is e^(aT), b (e^(aT) - 1)/a", "[discretize]") {
    const double T = 0.05, b = 0.6;
    for (double a : {-1.7, 2.3, -40.0}) {
        const StateSpace d = c2d(StateSpace(scalar(a), scalar(b), scalar(2.0), scalar(0.5)), T);
        INFO("a = " << a);
        CHECK(std::abs(d.A(0, 0) - std::exp(a * T)) <= 1e-14 * std::exp(a * T));
        const double bd = b * std::expm1(a * T) / a;
        CHECK(std::abs(d.B(0, 0) - bd) <= 1e-14 * std::abs(bd));
        CHECK(d.C(0, 0) == 2.0);
        CHECK(d.D(0, 0) == 0.5);
    }
}

TEST_CASE("ZOH of the double integrator is [[1, T], [0, 1]], [T^2/2, T]", "[discretize]") {
    const double T = 0.02;
    Mat A(2, 2), B(2, 1);
    A << 0, 1, 0, 0;
    B << 0, 1;
    const StateSpace d = c2d(StateSpace(A, B), T, C2dMethod::zoh);
    Mat Ad(2, 2), Bd(2, 1);
    Ad << 1, T, 0, 1;
    Bd << T * T / 2, T;
    CHECK(rel_error(d.A, Ad) < 1e-15);
    CHECK(rel_error(d.B, Bd) < 1e-15);
}

// ---------------------------------------------------------------- Tustin

TEST_CASE("Tustin of a scalar system matches the hand formula", "[discretize]") {
    const double a = -3.0, b = 2.0, c = 1.5, dd = 0.25, T = 0.1, al = 2.0 / T;
    const StateSpace sys(scalar(a), scalar(b), scalar(c), scalar(dd));
    const StateSpace d = c2d(sys, T, C2dMethod::tustin);
    // E = 1 - a/alpha = (alpha - a)/alpha: Ad = (alpha + a)/(alpha - a), Bd = 2 b/(alpha - a),
    // Cd = c alpha/(alpha - a), Dd = d + c b/(alpha - a).
    CHECK(d.A(0, 0) == Approx((al + a) / (al - a)).epsilon(1e-14));
    CHECK(d.B(0, 0) == Approx(2 * b / (al - a)).epsilon(1e-14));
    CHECK(d.C(0, 0) == Approx(c * al / (al - a)).epsilon(1e-14));
    CHECK(d.D(0, 0) == Approx(dd + c * b / (al - a)).epsilon(1e-14));
    CHECK(d.Ts == T);
    // Convention-free: Hd(z) = H(s) at s = alpha (z - 1)/(z + 1), H(s) = c b/(s - a) + d.
    for (cd z : {cd(0.3, 0.4), cd(-0.5, 0.1), cd(2.0, -1.0), cd(0.99, 0.0)}) {
        const cd s = al * (z - 1.0) / (z + 1.0);
        const cd H = c * b / (s - a) + dd;
        CHECK(std::abs(freq(d, z)(0, 0) - H) <= 1e-13 * std::abs(H));
    }
}

TEST_CASE("prewarped Tustin matches the continuous response exactly at the prewarp frequency",
          "[discretize]") {
    const double T = 0.02;
    // A lightly damped mode at 30 rad/s, and a random 4-state system.
    Mat A2(2, 2), B2(2, 1), C2(1, 2);
    A2 << 0, 1, -900, -3;
    B2 << 0, 900;
    C2 << 1, 0;
    for (const StateSpace& sys : {StateSpace(A2, B2, C2), random_stable(4, 2, 3, 11)}) {
        for (double w : {30.0, 5.0, 120.0}) {
            const StateSpace d = c2d(sys, T, C2dMethod::tustin, w);
            const Eigen::MatrixXcd Hc = freq(sys, cd(0.0, w));
            const Eigen::MatrixXcd Hd = freq(d, std::exp(cd(0.0, w * T)));
            INFO("w = " << w << " rel error " << crel(Hd, Hc));
            CHECK(crel(Hd, Hc) < 1e-11);
            // Without prewarp the match at w is only approximate, off by O((w T)^2/12) (5e-5 at
            // w T = 0.1): the test can see the difference.
            const StateSpace d0 = c2d(sys, T, C2dMethod::tustin);
            CHECK(crel(freq(d0, std::exp(cd(0.0, w * T))), Hc) > 1e-5);
        }
    }
}

// ---------------------------------------------------------------- FOH

TEST_CASE("FOH of x' = a x + b u matches the analytic triangle-hold integrals", "[discretize]") {
    const double T = 0.05, b = 0.7, c = 1.3, dd = 0.2;
    for (double a : {-1.7, 2.3, -40.0}) {
        const StateSpace d = c2d(StateSpace(scalar(a), scalar(b), scalar(c), scalar(dd)), T, C2dMethod::foh);
        // Phi = e^(aT), G1 = b (e^(aT) - 1)/a, G2 = int_0^T e^(a (T - s)) b s/T ds
        //     = b (e^(aT) - 1 - aT)/(a^2 T) (by parts);  Bd = G1 + (Phi - 1) G2, Dd = d + c G2.
        const double phi = std::exp(a * T);
        const double g1 = b * std::expm1(a * T) / a;
        const double g2 = b * (std::expm1(a * T) - a * T) / (a * a * T);
        INFO("a = " << a);
        CHECK(d.A(0, 0) == Approx(phi).epsilon(1e-14));
        CHECK(d.B(0, 0) == Approx(g1 + (phi - 1) * g2).epsilon(1e-13));
        CHECK(d.C(0, 0) == c);
        CHECK(d.D(0, 0) == Approx(dd + c * g2).epsilon(1e-13));
    }
}

TEST_CASE("FOH of the integrator is the trapezoidal rule and reproduces ramps exactly", "[discretize]") {
    const double T = 0.1, r = 2.5;
    const StateSpace d = c2d(StateSpace(scalar(0.0), scalar(1.0)), T, C2dMethod::foh);
    // xi[k+1] = xi[k] + T u[k], y = xi + (T/2) u: y[k] = sum of trapezoids.
    CHECK(d.A(0, 0) == Approx(1.0).epsilon(1e-15));
    CHECK(d.B(0, 0) == Approx(T).epsilon(1e-15));
    CHECK(d.D(0, 0) == Approx(T / 2).epsilon(1e-15));
    const Eigen::Index N = 50;
    Eigen::VectorXd t(N);
    Mat u(N, 1);
    for (Eigen::Index k = 0; k < N; ++k) { t(k) = k * T; u(k, 0) = r * t(k); }
    const Response res = lsim(d, u, t, Eigen::VectorXd::Zero(1));
    for (Eigen::Index k = 0; k < N; ++k) CHECK(res.y(k, 0) == Approx(r * t(k) * t(k) / 2).epsilon(1e-12).margin(1e-15));
}

TEST_CASE("FOH lsim of a ramp input matches the exact continuous solution", "[discretize]") {
    const double T = 0.05, r = 1.7;
    const Eigen::Index N = 80;
    Eigen::VectorXd t(N);
    Mat u(N, 1);
    for (Eigen::Index k = 0; k < N; ++k) { t(k) = k * T; u(k, 0) = r * t(k); }

    SECTION("double integrator: x1 = r t^3/6, x2 = r t^2/2") {
        Mat A(2, 2), B(2, 1);
        A << 0, 1, 0, 0;
        B << 0, 1;
        // Measure both states. u[0] = 0, so the FOH state starts at xi[0] = x(0) - G2 u[0] = 0.
        const Response res = lsim(c2d(StateSpace(A, B), T, C2dMethod::foh), u, t, Eigen::VectorXd::Zero(2));
        for (Eigen::Index k = 0; k < N; ++k) {
            const double tk = t(k);
            CHECK(res.y(k, 0) == Approx(r * tk * tk * tk / 6).epsilon(1e-12).margin(1e-15));
            CHECK(res.y(k, 1) == Approx(r * tk * tk / 2).epsilon(1e-12).margin(1e-15));
        }
    }
    SECTION("x' = a x + b u: x = b r (e^(at) - 1 - a t)/a^2") {
        const double a = -2.2, b = 0.9;
        const Response res =
            lsim(c2d(StateSpace(scalar(a), scalar(b)), T, C2dMethod::foh), u, t, Eigen::VectorXd::Zero(1));
        for (Eigen::Index k = 0; k < N; ++k) {
            const double x = b * r * (std::expm1(a * t(k)) - a * t(k)) / (a * a);
            CHECK(res.y(k, 0) == Approx(x).epsilon(1e-12).margin(1e-15));
        }
    }
}

TEST_CASE("FOH is exact for piecewise-linear inputs on a random system (vs RK4)", "[discretize]") {
    const StateSpace sys = random_stable(3, 2, 2, 21);
    const double T = 0.05;
    const Eigen::Index N = 60;
    const Mat u = random_matrix(N, 2, 22);
    const Eigen::VectorXd x0 = random_matrix(3, 1, 23);
    const StateSpace d = c2d(sys, T, C2dMethod::foh);
    Eigen::VectorXd t(N);
    for (Eigen::Index k = 0; k < N; ++k) t(k) = k * T;
    // The FOH state is xi[k] = x[k] - G2 u[k], so start it at xi[0] = x(0) - G2 u[0]. G2 is
    // read off the FOH model of the full-state output (C = I, D = 0), whose Dd = D + C G2 = G2.
    const StateSpace full(sys.A, sys.B, Mat::Identity(3, 3), Mat::Zero(3, 2));
    const Mat G2 = c2d(full, T, C2dMethod::foh).D;
    const Eigen::VectorXd xi0 = x0 - G2 * u.row(0).transpose();
    const Response res = lsim(d, u, t, xi0);
    const Mat X = rk4_foh(sys, u, T, x0, 200);
    const Mat Y = X * sys.C.transpose() + u * sys.D.transpose();
    const double e = rel_error(res.y, Y);
    INFO("rel error vs RK4 " << e);
    CHECK(e < 1e-10);
}

// ---------------------------------------------------------------- d2c

TEST_CASE("d2c(c2d(sys)) round-trips on random stable systems", "[discretize]") {
    for (unsigned seed : {1u, 5u, 9u, 13u, 17u}) {
        for (double T : {0.001, 0.05, 0.3}) {
            const StateSpace sys = random_stable(4, 2, 3, seed);
            const StateSpace back = d2c(c2d(sys, T));
            INFO("seed " << seed << " T " << T << ": A " << rel_error(back.A, sys.A) << ", B "
                         << rel_error(back.B, sys.B));
            CHECK(rel_error(back.A, sys.A) < 1e-10);
            CHECK(rel_error(back.B, sys.B) < 1e-10);
            CHECK(back.C == sys.C);
            CHECK(back.D == sys.D);
            CHECK(back.Ts == 0.0);
        }
    }
}

TEST_CASE("d2c of the furuta seed's Octave Ad, Bd recovers A and B", "[discretize]") {
    const auto& s = seed_values()["furuta"];
    const StateSpace d(to_matrix(s["c2d_zoh_Ts_0.001"]["Ad"]), to_matrix(s["c2d_zoh_Ts_0.001"]["Bd"]), {}, {},
                       0.001);
    const StateSpace c = d2c(d);
    // The seed has 12 significant digits; dividing the log by Ts = 1e-3 magnifies that.
    CHECK(rel_error(c.A, to_matrix(s["A"])) < 1e-8);
    CHECK(rel_error(c.B, to_matrix(s["B"])) < 1e-8);
}

TEST_CASE("parse_c2d_method and to_string", "[discretize]") {
    CHECK(parse_c2d_method("zoh") == C2dMethod::zoh);
    CHECK(parse_c2d_method("foh") == C2dMethod::foh);
    CHECK(parse_c2d_method("tustin") == C2dMethod::tustin);
    CHECK(parse_c2d_method("bilinear") == C2dMethod::tustin);
    for (C2dMethod m : {C2dMethod::zoh, C2dMethod::foh, C2dMethod::tustin})
        CHECK(parse_c2d_method(to_string(m)) == m);
}

// ---------------------------------------------------------------- bad inputs

TEST_CASE("c2d rejects Ts <= 0 or NaN", "[discretize]") {
    const StateSpace sys(scalar(-1.0), scalar(1.0));
    for (double Ts : {0.0, -0.01, std::nan("")}) {
        try {
            c2d(sys, Ts);
            FAIL("no exception for Ts = " << Ts);
        } catch (const ValueError& e) {
            CHECK(e.field() == "Ts");
            CHECK_THAT(e.what(), Contains("> 0"));
        }
    }
}

TEST_CASE("c2d rejects an already-discrete model", "[discretize]") {
    const StateSpace sys(scalar(0.5), scalar(1.0), {}, {}, 0.1);
    try {
        c2d(sys, 0.1);
        FAIL("no exception");
    } catch (const ValueError& e) {
        CHECK(e.field() == "model.Ts");
        CHECK_THAT(e.what(), Contains("already discrete"));
    }
}

TEST_CASE("parse_c2d_method rejects an unknown name", "[discretize]") {
    try {
        parse_c2d_method("matched");
        FAIL("no exception");
    } catch (const ValueError& e) {
        CHECK(e.field() == "method");
        CHECK_THAT(e.what(), Contains("\"matched\"") && Contains("\"tustin\""));
    }
}

TEST_CASE("c2d rejects a prewarp frequency at or beyond Nyquist", "[discretize]") {
    const StateSpace sys(scalar(-1.0), scalar(1.0));
    const double Ts = 0.01, nyquist = 3.14159265358979323846 / Ts;
    for (double w : {nyquist, 1.5 * nyquist}) {
        try {
            c2d(sys, Ts, C2dMethod::tustin, w);
            FAIL("no exception for w = " << w);
        } catch (const ValueError& e) {
            CHECK(e.field() == "prewarp_rad_s");
            CHECK_THAT(e.what(), Contains("Nyquist"));
        }
    }
    CHECK_NOTHROW(c2d(sys, Ts, C2dMethod::tustin, 0.99 * nyquist));
}

TEST_CASE("c2d rejects a negative or non-finite prewarp frequency", "[discretize]") {
    const StateSpace sys(scalar(-1.0), scalar(1.0));
    for (double w : {-1.0, std::nan(""), HUGE_VAL}) {
        try {
            c2d(sys, 0.01, C2dMethod::tustin, w);
            FAIL("no exception for w = " << w);
        } catch (const ValueError& e) {
            CHECK(e.field() == "prewarp_rad_s");
            CHECK_THAT(e.what(), Contains("finite frequency > 0"));
        }
    }
}

TEST_CASE("c2d rejects a prewarp frequency for zoh and foh", "[discretize]") {
    const StateSpace sys(scalar(-1.0), scalar(1.0));
    for (C2dMethod m : {C2dMethod::zoh, C2dMethod::foh}) {
        try {
            c2d(sys, 0.01, m, 10.0);
            FAIL("no exception for " << to_string(m));
        } catch (const ValueError& e) {
            CHECK(e.field() == "prewarp_rad_s");
            CHECK_THAT(e.what(), Contains("only applies to the tustin"));
        }
    }
}

TEST_CASE("Tustin rejects A with an eigenvalue at 2/Ts", "[discretize]") {
    const double Ts = 0.1;
    Mat A(2, 2);
    A << 2.0 / Ts, 1.0, 0.0, -3.0;
    try {
        c2d(StateSpace(A, Mat::Ones(2, 1)), Ts, C2dMethod::tustin);
        FAIL("no exception");
    } catch (const ValueError& e) {
        CHECK(e.field() == "Ts");
        CHECK_THAT(e.what(), Contains("eigenvalue 20") && Contains("choose a different Ts"));
    }
    // With prewarp w the singular point is alpha = w/tan(w Ts/2), and the error names the prewarp.
    const double w = 10.0, alpha = w / std::tan(w * Ts / 2.0);
    A(0, 0) = alpha;
    try {
        c2d(StateSpace(A, Mat::Ones(2, 1)), Ts, C2dMethod::tustin, w);
        FAIL("no exception");
    } catch (const ValueError& e) {
        CHECK(e.field() == "prewarp_rad_s");
        CHECK_THAT(e.what(), Contains("w/tan(w Ts/2)"));
    }
}

TEST_CASE("d2c rejects a continuous model", "[discretize]") {
    try {
        d2c(StateSpace(scalar(-1.0), scalar(1.0)));
        FAIL("no exception");
    } catch (const ValueError& e) {
        CHECK(e.field() == "model.Ts");
        CHECK_THAT(e.what(), Contains("continuous"));
    }
}

TEST_CASE("d2c rejects Ad with a negative real eigenvalue", "[discretize]") {
    Mat Ad(2, 2);
    Ad << -0.5, 0.1, 0.0, 0.9;
    try {
        d2c(StateSpace(Ad, Mat::Ones(2, 1), {}, {}, 0.01));
        FAIL("no exception");
    } catch (const ValueError& e) {
        CHECK(e.field() == "model.A");
        CHECK_THAT(e.what(), Contains("-0.5") && Contains("negative real axis"));
    }
}

TEST_CASE("d2c rejects a singular Ad (eigenvalue 0)", "[discretize]") {
    Mat Ad(2, 2);
    Ad << 0.0, 1.0, 0.0, 0.9;
    try {
        d2c(StateSpace(Ad, Mat::Ones(2, 1), {}, {}, 0.01));
        FAIL("no exception");
    } catch (const ValueError& e) {
        CHECK(e.field() == "model.A");
        CHECK_THAT(e.what(), Contains("no real matrix logarithm"));
    }
}

TEST_CASE("c2d rejects a model whose members were reassigned to bad shapes", "[discretize]") {
    StateSpace sys(Mat::Identity(2, 2), Mat::Ones(2, 1));
    sys.B = Mat::Ones(3, 1);
    try {
        c2d(sys, 0.1);
        FAIL("no exception");
    } catch (const DimensionError& e) {
        CHECK(e.field() == "model.B");
        CHECK_THAT(e.what(), Contains("must have 2 rows"));
    }
}
