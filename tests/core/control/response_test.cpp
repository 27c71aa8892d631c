#include <catch2/catch.hpp>

#include <cmath>

#include "core/control/errors.hpp"
#include "core/control/response.hpp"
#include "support/seed_values.hpp"

using namespace fulcrum::core;
using fulcrum::test::random_matrix;
using fulcrum::test::rel_error;
using Catch::Matchers::Contains;

namespace {

using Mat = Eigen::MatrixXd;
using Vec = Eigen::VectorXd;

using fulcrum::test::scalar;

Vec uniform_t(Eigen::Index N, double t0, double dt) {
    Vec t(N);
    for (Eigen::Index k = 0; k < N; ++k) t(k) = t0 + k * dt;
    return t;
}

// Classic RK4 on dx/dt = A x + B u[k] with u held over each sample interval, `sub` substeps
// per interval: an integration independent of the matrix exponential used by lsim.
Mat rk4_held(const StateSpace& sys, const Mat& u, double dt, const Vec& x0, int sub) {
    const Eigen::Index N = u.rows();
    Mat X(N, sys.n());
    Vec x = x0;
    X.row(0) = x.transpose();
    const double h = dt / sub;
    for (Eigen::Index k = 0; k + 1 < N; ++k) {
        const Vec Bu = sys.B * u.row(k).transpose();
        auto f = [&](const Vec& xx) -> Vec { return sys.A * xx + Bu; };
        for (int j = 0; j < sub; ++j) {
            const Vec k1 = f(x);
            const Vec k2 = f(x + 0.5 * h * k1);
            const Vec k3 = f(x + 0.5 * h * k2);
            const Vec k4 = f(x + h * k3);
            x += (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        }
        X.row(k + 1) = x.transpose();
    }
    return X;
}

}  // namespace

TEST_CASE("initial of x' = -a x is e^(-a t) x0", "[response]") {
    const double a = 2.5, x0 = 1.3, dt = 0.01;
    const Response r = initial(StateSpace(scalar(-a), scalar(1.0)), Vec::Constant(1, x0), 2.0, dt);
    REQUIRE(r.t.size() == 201);
    REQUIRE(r.x.rows() == 201);
    REQUIRE(r.y.rows() == 201);
    REQUIRE(r.u.rows() == 201);
    for (Eigen::Index k = 0; k < r.t.size(); ++k) {
        CHECK(r.t(k) == k * dt);
        CHECK(std::abs(r.x(k, 0) - std::exp(-a * k * dt) * x0) <= 1e-12 * x0);
        CHECK(r.y(k, 0) == r.x(k, 0));
        CHECK(r.u(k, 0) == 0.0);
    }
}

TEST_CASE("initial of the harmonic oscillator is cos / sin", "[response]") {
    const double w = 7.0;
    Mat A(2, 2);
    A << 0, 1, -w * w, 0;
    Vec x0(2);
    x0 << 0.4, 0.0;
    const Response r = initial(StateSpace(A, Mat::Zero(2, 1)), x0, 3.0, 0.005);
    for (Eigen::Index k = 0; k < r.t.size(); ++k) {
        const double t = r.t(k);
        CHECK(std::abs(r.x(k, 0) - 0.4 * std::cos(w * t)) <= 1e-12);
        CHECK(std::abs(r.x(k, 1) + 0.4 * w * std::sin(w * t)) <= 1e-11);
    }
}

TEST_CASE("initial and step sample count is floor(t_final/dt + 1e-9) + 1", "[response]") {
    const StateSpace sys(scalar(-1.0), scalar(1.0));
    const Vec x0 = Vec::Ones(1);
    CHECK(initial(sys, x0, 1.0, 0.1).t.size() == 11);
    CHECK(initial(sys, x0, 0.3, 0.1).t.size() == 4);  // 0.3/0.1 = 2.9999999999999996
    CHECK(initial(sys, x0, 0.25, 0.1).t.size() == 3);
    CHECK(initial(sys, x0, 0.0, 0.1).t.size() == 1);
    CHECK(step(sys, 0.3, 0.1).t.size() == 4);
    // A discrete model uses its own Ts; dt is ignored.
    const StateSpace d(scalar(0.5), scalar(1.0), {}, {}, 0.1);
    const Response r = initial(d, x0, 0.3, 123.0);
    REQUIRE(r.t.size() == 4);
    CHECK(r.t(3) == Approx(0.3));
    CHECK(r.x(3, 0) == Approx(0.125));
}

TEST_CASE("step of a first-order lag is 1 - e^(-t/tau)", "[response]") {
    const double tau = 0.4, dt = 0.01;
    const StateSpace lag(scalar(-1.0 / tau), scalar(1.0 / tau));
    const Response r = step(lag, 3.0, dt);
    REQUIRE(r.t.size() == 301);
    for (Eigen::Index k = 0; k < r.t.size(); ++k) {
        CHECK(std::abs(r.y(k, 0) - (1.0 - std::exp(-k * dt / tau))) <= 1e-12);
        CHECK(r.u(k, 0) == 1.0);
    }
}

TEST_CASE("step drives only the chosen input", "[response]") {
    // Two decoupled lags; a step on input 1 moves only state 1.
    Mat A(2, 2), B(2, 2);
    A << -1, 0, 0, -2;
    B << 1, 0, 0, 2;
    const Response r = step(StateSpace(A, B), 2.0, 0.05, 1);
    for (Eigen::Index k = 0; k < r.t.size(); ++k) {
        CHECK(r.x(k, 0) == 0.0);
        CHECK(std::abs(r.x(k, 1) - (1.0 - std::exp(-2.0 * r.t(k)))) <= 1e-12);
        CHECK(r.u(k, 0) == 0.0);
        CHECK(r.u(k, 1) == 1.0);
    }
}

TEST_CASE("lsim of a random 4-state system with a held input matches RK4", "[response]") {
    Mat A = random_matrix(4, 4, 31);
    A -= (A.eigenvalues().real().maxCoeff() + 0.3) * Mat::Identity(4, 4);
    const StateSpace sys(A, random_matrix(4, 2, 32), random_matrix(3, 4, 33), random_matrix(3, 2, 34));
    const double dt = 0.02, t0 = 1.5;
    const Eigen::Index N = 150;
    const Mat u = random_matrix(N, 2, 35);
    const Vec x0 = random_matrix(4, 1, 36);
    const Vec t = uniform_t(N, t0, dt);
    const Response r = lsim(sys, u, t, x0);
    CHECK(r.t == t);
    CHECK(r.u == u);
    const Mat X = rk4_held(sys, u, dt, x0, 100);
    const Mat Y = X * sys.C.transpose() + u * sys.D.transpose();
    const double ex = rel_error(r.x, X), ey = rel_error(r.y, Y);
    INFO("rel error vs RK4: x " << ex << ", y " << ey);
    CHECK(ex < 1e-10);
    CHECK(ey < 1e-10);
}

TEST_CASE("lsim of a discrete model is its recursion", "[response]") {
    const StateSpace d(0.5 * random_matrix(3, 3, 41), random_matrix(3, 2, 42), random_matrix(2, 3, 43),
                       random_matrix(2, 2, 44), 0.05);
    const Eigen::Index N = 40;
    const Mat u = random_matrix(N, 2, 45);
    const Vec x0 = random_matrix(3, 1, 46);
    const Response r = lsim(d, u, uniform_t(N, 2.0, 0.05), x0);
    Vec x = x0;
    for (Eigen::Index k = 0; k < N; ++k) {
        const Vec uk = u.row(k).transpose();
        const Vec y = d.C * x + d.D * uk;
        CHECK((r.x.row(k).transpose() - x).cwiseAbs().maxCoeff() <= 1e-12 * (1.0 + x.cwiseAbs().maxCoeff()));
        CHECK((r.y.row(k).transpose() - y).cwiseAbs().maxCoeff() <= 1e-12 * (1.0 + y.cwiseAbs().maxCoeff()));
        x = d.A * x + d.B * uk;
    }
}

TEST_CASE("lsim with a single sample returns x0 and C x0 + D u0", "[response]") {
    const StateSpace sys(-Mat::Identity(2, 2), Mat::Ones(2, 1), Mat::Ones(1, 2), scalar(3.0));
    Vec x0(2);
    x0 << 1.0, 2.0;
    const Response r = lsim(sys, scalar(0.5), Vec::Constant(1, 7.0), x0);
    REQUIRE(r.x.rows() == 1);
    CHECK(r.x.row(0) == x0.transpose());
    CHECK(r.y(0, 0) == 3.0 + 1.5);
}

// ---------------------------------------------------------------- bad inputs

TEST_CASE("initial and lsim reject x0 of the wrong length", "[response]") {
    const StateSpace sys(-Mat::Identity(3, 3), Mat::Ones(3, 1));
    try {
        initial(sys, Vec::Ones(2), 1.0, 0.1);
        FAIL("no exception");
    } catch (const DimensionError& e) {
        CHECK(e.field() == "x0");
        CHECK_THAT(e.what(), Contains("x0 has 2 entries") && Contains("3 states"));
    }
    try {
        lsim(sys, Mat::Zero(5, 1), uniform_t(5, 0.0, 0.1), Vec::Ones(4));
        FAIL("no exception");
    } catch (const DimensionError& e) {
        CHECK(e.field() == "x0");
    }
}

TEST_CASE("lsim rejects u of the wrong shape", "[response]") {
    const StateSpace sys(-Mat::Identity(2, 2), Mat::Ones(2, 2));
    const Vec t = uniform_t(10, 0.0, 0.1);
    for (const Mat& u : {Mat(Mat::Zero(9, 2)), Mat(Mat::Zero(10, 1)), Mat(Mat::Zero(2, 10))}) {
        try {
            lsim(sys, u, t, Vec::Zero(2));
            FAIL("no exception for u " << u.rows() << "x" << u.cols());
        } catch (const DimensionError& e) {
            CHECK(e.field() == "u");
            CHECK_THAT(e.what(), Contains("must be 10x2"));
        }
    }
}

TEST_CASE("lsim rejects non-uniform t", "[response]") {
    const StateSpace sys(scalar(-1.0), scalar(1.0));
    Vec t = uniform_t(10, 0.0, 0.1);
    t(4) += 1e-4;
    try {
        lsim(sys, Mat::Zero(10, 1), t, Vec::Zero(1));
        FAIL("no exception");
    } catch (const ValueError& e) {
        CHECK(e.field() == "t");
        CHECK_THAT(e.what(), Contains("uniform"));
    }
    // Rounding at the 1e-12 level is accepted.
    Vec t2 = uniform_t(10, 0.0, 0.1);
    t2(4) += 1e-13;
    CHECK_NOTHROW(lsim(sys, Mat::Zero(10, 1), t2, Vec::Zero(1)));
}

TEST_CASE("lsim rejects decreasing t", "[response]") {
    const StateSpace sys(scalar(-1.0), scalar(1.0));
    try {
        lsim(sys, Mat::Zero(5, 1), uniform_t(5, 1.0, -0.1), Vec::Zero(1));
        FAIL("no exception");
    } catch (const ValueError& e) {
        CHECK(e.field() == "t");
        CHECK_THAT(e.what(), Contains("increasing"));
    }
}

TEST_CASE("lsim rejects empty t", "[response]") {
    const StateSpace sys(scalar(-1.0), scalar(1.0));
    try {
        lsim(sys, Mat::Zero(0, 1), Vec(0), Vec::Zero(1));
        FAIL("no exception");
    } catch (const DimensionError& e) {
        CHECK(e.field() == "t");
        CHECK_THAT(e.what(), Contains("at least one sample"));
    }
}

TEST_CASE("lsim of a discrete model rejects a t step other than its Ts", "[response]") {
    const StateSpace d(scalar(0.5), scalar(1.0), {}, {}, 0.1);
    try {
        lsim(d, Mat::Zero(5, 1), uniform_t(5, 0.0, 0.2), Vec::Zero(1));
        FAIL("no exception");
    } catch (const ValueError& e) {
        CHECK(e.field() == "t");
        CHECK_THAT(e.what(), Contains("Ts = 0.1"));
    }
}

TEST_CASE("initial rejects dt <= 0 for a continuous model", "[response]") {
    const StateSpace sys(scalar(-1.0), scalar(1.0));
    for (double dt : {0.0, -0.1, std::nan("")}) {
        try {
            initial(sys, Vec::Ones(1), 1.0, dt);
            FAIL("no exception for dt = " << dt);
        } catch (const ValueError& e) {
            CHECK(e.field() == "dt");
            CHECK_THAT(e.what(), Contains("> 0"));
        }
    }
}

TEST_CASE("initial and step reject a negative or non-finite t_final", "[response]") {
    const StateSpace sys(scalar(-1.0), scalar(1.0));
    for (double tf : {-1.0, std::nan(""), HUGE_VAL}) {
        try {
            step(sys, tf, 0.1);
            FAIL("no exception for t_final = " << tf);
        } catch (const ValueError& e) {
            CHECK(e.field() == "t_final");
            CHECK_THAT(e.what(), Contains(">= 0"));
        }
    }
    try {
        initial(sys, Vec::Ones(1), 1e6, 1e-6);
        FAIL("no exception");
    } catch (const ValueError& e) {
        CHECK(e.field() == "t_final");
        CHECK_THAT(e.what(), Contains("samples"));
    }
}

TEST_CASE("step rejects an input index out of range", "[response]") {
    const StateSpace sys(-Mat::Identity(2, 2), Mat::Ones(2, 2));
    for (Eigen::Index i : {Eigen::Index(-1), Eigen::Index(2)}) {
        try {
            step(sys, 1.0, 0.1, i);
            FAIL("no exception for input " << i);
        } catch (const ValueError& e) {
            CHECK(e.field() == "input");
            CHECK_THAT(e.what(), Contains("from 0 to 1"));
        }
    }
}
