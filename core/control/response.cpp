#include "core/control/response.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <string>

#include "core/control/checks.hpp"
#include "core/control/discretize.hpp"
#include "core/control/errors.hpp"

namespace fulcrum::core {

namespace {

// Above this many samples a response would take gigabytes; it is almost surely a unit slip.
constexpr double kMaxSamples = 1e7;
// Relative tolerance on the sample step (uniformity of t, and t's step against a model's Ts).
constexpr double kStepTol = 1e-9;

// The recursion x[k+1] = Ad x[k] + Bd u[k], y[k] = C x[k] + D u[k] on rows (samples).
// For a continuous model (Ad, Bd) is the ZOH discretization at dt: exact, not an
// integration scheme, whenever u is held constant over each step (Van Loan 1978; see
// discretize.cpp), so the step size only sets where the response is sampled.
Response simulate(const StateSpace& model, const Eigen::MatrixXd& u, Eigen::VectorXd t,
                  const Eigen::VectorXd& x0, double dt) {
    const Eigen::Index N = u.rows();
    Response r;
    r.t = std::move(t);
    r.u = u;
    r.x.resize(N, model.n());
    r.x.row(0) = x0.transpose();
    if (N > 1) {
        const StateSpace d = model.is_discrete() ? model : c2d(model, dt, C2dMethod::zoh);
        const Eigen::MatrixXd AdT = d.A.transpose(), BdT = d.B.transpose();
        for (Eigen::Index k = 0; k + 1 < N; ++k)
            r.x.row(k + 1) = r.x.row(k) * AdT + u.row(k) * BdT;
    }
    r.y = r.x * model.C.transpose() + u * model.D.transpose();
    return r;
}

// A StateSpace's members can be assigned after construction; re-run its constructor's checks
// (DimensionError / NonFiniteError / ValueError naming "A", "B", "C", "D", "Ts").
void check_response_model(const StateSpace& model) {
    (void)StateSpace(model.A, model.B, model.C, model.D, model.Ts);
}

void check_x0(const StateSpace& model, const Eigen::Ref<const Eigen::VectorXd>& x0) {
    if (x0.size() != model.n())
        throw DimensionError("x0", "x0 has " + std::to_string(x0.size()) + " entries but the model has " +
                                       std::to_string(model.n()) + " states; give one initial value per state");
    require_finite("x0", x0);
}

// Step of a discrete model is its Ts; of a continuous one, dt (> 0).
double sample_step(const StateSpace& model, double dt) {
    if (model.is_discrete()) return model.Ts;
    require_positive("dt", dt);
    return dt;
}

// N = floor(t_final/dt + 1e-9) + 1 samples at t = k dt; the 1e-9 keeps t_final = 0.3, dt = 0.1
// at 4 samples although 0.3/0.1 = 2.9999999999999996 in floating point.
Eigen::Index sample_count(double t_final, double dt) {
    if (!std::isfinite(t_final) || t_final < 0.0)
        throw ValueError("t_final", "t_final must be a finite time >= 0 in seconds, got " + format_number(t_final));
    const double steps = std::floor(t_final / dt + 1e-9);
    if (!(steps + 1.0 <= kMaxSamples))
        throw ValueError("t_final", "t_final = " + format_number(t_final) + " s at a step of " + format_number(dt) +
                                        " s gives more than " + format_number(kMaxSamples) +
                                        " samples; shorten t_final or use a larger step");
    return static_cast<Eigen::Index>(steps) + 1;
}

Eigen::VectorXd sample_times(Eigen::Index N, double dt) {
    Eigen::VectorXd t(N);
    for (Eigen::Index k = 0; k < N; ++k) t(k) = static_cast<double>(k) * dt;
    return t;
}

}  // namespace

Response initial(const StateSpace& model, const Eigen::Ref<const Eigen::VectorXd>& x0, double t_final,
                 double dt) {
    check_response_model(model);
    check_x0(model, x0);
    const double h = sample_step(model, dt);
    const Eigen::Index N = sample_count(t_final, h);
    return simulate(model, Eigen::MatrixXd::Zero(N, model.m()), sample_times(N, h), x0, h);
}

Response step(const StateSpace& model, double t_final, double dt, Eigen::Index input) {
    check_response_model(model);
    if (input < 0 || input >= model.m())
        throw ValueError("input", "input = " + std::to_string(input) + " but the model has " +
                                      std::to_string(model.m()) + " inputs; give a 0-based index from 0 to " +
                                      std::to_string(model.m() - 1));
    const double h = sample_step(model, dt);
    const Eigen::Index N = sample_count(t_final, h);
    Eigen::MatrixXd u = Eigen::MatrixXd::Zero(N, model.m());
    u.col(input).setOnes();
    return simulate(model, u, sample_times(N, h), Eigen::VectorXd::Zero(model.n()), h);
}

Response lsim(const StateSpace& model, const Eigen::Ref<const Eigen::MatrixXd>& u,
              const Eigen::Ref<const Eigen::VectorXd>& t, const Eigen::Ref<const Eigen::VectorXd>& x0) {
    check_response_model(model);
    const Eigen::Index N = t.size();
    if (N < 1) throw DimensionError("t", "t is empty; give at least one sample time");
    require_finite("t", t);
    if (u.rows() != N || u.cols() != model.m())
        throw DimensionError("u", "u is " + shape_string(u) + " but must be " + std::to_string(N) + "x" +
                                      std::to_string(model.m()) + " (one row per sample of t, one column "
                                      "per model input)");
    require_finite("u", u);
    check_x0(model, x0);

    double dt = 0.0;
    if (N > 1) {
        dt = (t(N - 1) - t(0)) / static_cast<double>(N - 1);
        if (!(dt > 0.0))
            throw ValueError("t", "t must be increasing, but t goes from " + format_number(t(0)) + " to " +
                                      format_number(t(N - 1)) + " s");
        // Each step must equal the mean step to kStepTol relative, with room for the rounding
        // of t itself (a few ulps of the largest |t|).
        const double tmax = std::max(std::abs(t(0)), std::abs(t(N - 1)));
        const double tol = kStepTol * dt + 8.0 * std::numeric_limits<double>::epsilon() * tmax;
        for (Eigen::Index k = 0; k + 1 < N; ++k) {
            const double h = t(k + 1) - t(k);
            if (!(std::abs(h - dt) <= tol))
                throw ValueError("t", "t must be uniform and increasing: step " + std::to_string(k + 1) +
                                          " (t[" + std::to_string(k) + "] = " + format_number(t(k)) + " to t[" +
                                          std::to_string(k + 1) + "] = " + format_number(t(k + 1)) + ") is " +
                                          format_number(h) + " s but the mean step is " + format_number(dt) + " s");
        }
        if (model.is_discrete() && std::abs(dt - model.Ts) > kStepTol * model.Ts)
            throw ValueError("t", "t steps by " + format_number(dt) + " s but the discrete model's sample time is Ts = " +
                                      format_number(model.Ts) + " s; sample t at the model's Ts");
    }
    return simulate(model, u, t, x0, dt);
}

}  // namespace fulcrum::core
