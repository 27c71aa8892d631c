// core/identify/validation.hpp and model_simulation.hpp: the model's response to a recorded
// experiment against references computed here (an RK4 of the plant's own derivatives, the
// metrics' definitions), the wrapped angle compared as a continuous series.
#include "core/identify/validation.hpp"

#include <catch2/catch.hpp>
#include <cmath>

#include "core/control/errors.hpp"
#include "core/identify/model_simulation_impl.hpp"
#include "core/plants/qube.hpp"
#include "support/synthetic_qube.hpp"

using namespace fulcrum::core;
using fulcrum::test::synthetic_qube;
using fulcrum::test::SyntheticQube;

TEST_CASE("the model simulation is RK4 with the input held, on double and on sensitivities alike", "[identify]") {
    const Qube qube;
    SyntheticQube s;
    s.duration_s = 2.0;
    const Experiment e = synthetic_qube(qube, s);
    SimulationOptions o;
    o.max_step_s = 1e-3;  // 2 substeps of each 2 ms sample
    REQUIRE(substeps(0.002, o) == 2);
    const SimulatedOutputs sim = simulate_outputs(qube, e, LoopModel{}, o);
    REQUIRE(sim.finite == e.t.size());
    // Reference: the test's own RK4 of the plant's derivatives, the same steps.
    Eigen::VectorXd x = e.x0;
    for (Eigen::Index k = 0; k < e.t.size(); ++k) {
        CHECK(sim.y(k, 0) == Approx(x(0)).margin(1e-12));
        CHECK(wrap_pi(sim.y(k, 1) - x(1)) == Approx(0.0).margin(1e-12));
        for (int j = 0; j < 2; ++j) x = fulcrum::test::rk4_step(qube, x, e.u(k), 1e-3);
    }
    // The pendulum hangs at pi: the simulated series is continuous across the wrap at +-pi.
    for (Eigen::Index k = 1; k < e.t.size(); ++k) CHECK(std::abs(sim.y(k, 1) - sim.y(k - 1, 1)) < 0.1);
    // The sensitivity path gives the same values (the smooth QUBE has no constraints).
    std::vector<Sensitivity> theta;
    for (const auto& p : qube.parameters()) theta.emplace_back(p.value);
    std::vector<Sensitivity> xs;
    for (int i = 0; i < 4; ++i) xs.emplace_back(e.x0(i));
    const identify_detail::SensitivityRhs rhs{qube, theta.data()};
    Eigen::Index visited = 0;
    identify_detail::simulate<Sensitivity>(rhs, qube, e, LoopModel{}, o, 0, e.t.size() - 1, xs,
                                           [&](Eigen::Index k, const std::vector<Sensitivity>& v) {
                                               CHECK(v[0].value() == Approx(sim.y(k, 0)).margin(1e-12));
                                               CHECK(v[1].value() == Approx(sim.y(k, 1)).margin(1e-12));
                                               ++visited;
                                           });
    CHECK(visited == e.t.size());
}

TEST_CASE("validation of the true model on quantized data: MSE at the quantization's q^2/12, fits near 100 %",
          "[identify]") {
    const Qube truth;
    const Experiment e = synthetic_qube(truth, SyntheticQube{});
    const Validation v = validate_model(truth, e, LoopModel{});
    REQUIRE(v.outputs.size() == 2);
    CHECK_FALSE(v.diverged);
    const double q = truth.quantization_steps()(0);
    for (const auto& f : v.outputs) {
        INFO(f.output);
        CHECK(f.unit == "rad");
        // The residual is the rounding to a count (plus the integrators' difference, far smaller).
        CHECK(f.mse == Approx(q * q / 12.0).epsilon(0.2));
        REQUIRE(f.fit_percent.defined());
        CHECK(*f.fit_percent.value > 98.0);
    }
    CHECK(v.outputs[0].output == "arm");
    // MSE and fit from their definitions on the returned series.
    const Eigen::VectorXd d = v.measured.col(1) - v.simulated.col(1);
    CHECK(v.outputs[1].mse == Approx(d.squaredNorm() / static_cast<double>(d.size())).epsilon(1e-12));
    const Eigen::VectorXd c = v.measured.col(1).array() - v.measured.col(1).mean();
    CHECK(*v.outputs[1].fit_percent.value == Approx(100.0 * (1.0 - d.norm() / c.norm())).epsilon(1e-12));
    // The measured pendulum was unwrapped around pi (it crossed +-pi while swinging).
    CHECK(v.measured.col(1).maxCoeff() > fulcrum::kPi);
    CHECK(v.measured.col(1).minCoeff() < fulcrum::kPi);

    // A wrong damping fits worse.
    QubeParams wrong = truth.params();
    wrong.b_p *= 10;
    const Validation w = validate_model(Qube(wrong), e, LoopModel{});
    CHECK(w.outputs[1].mse > 10 * v.outputs[1].mse);
    CHECK(*w.outputs[1].fit_percent.value < *v.outputs[1].fit_percent.value);
}

TEST_CASE("a closed-loop validation runs the model's own loop, u = -K x + e, saturated", "[identify]") {
    // The upright QUBE with a stabilizing gain: open loop it falls, in the model's loop it balances.
    const Qube qube;
    Experiment e;
    e.name = "balance";
    const Eigen::Index N = 1001;
    e.t = Eigen::VectorXd::LinSpaced(N, 0.0, 2.0);
    e.outputs = {0, 1};
    e.y = Eigen::MatrixXd::Zero(N, 2);
    e.x0 = Eigen::Vector4d(0.0, 0.05, 0.0, 0.0);
    LoopModel loop;
    loop.closed = true;
    loop.K = Eigen::RowVector4d(-2.0, 30.0, -1.0, 2.5);
    loop.u_limit_v = 10.0;
    const SimulatedOutputs sim = simulate_outputs(qube, e, loop);
    REQUIRE(sim.finite == N);
    CHECK(std::abs(sim.y(N - 1, 1)) < 0.01);
    // Reference: the same loop stepped here.
    Eigen::VectorXd x = e.x0;
    for (Eigen::Index k = 0; k + 1 < N; ++k) {
        const double u = std::clamp(-(loop.K * x)(0), -10.0, 10.0);
        for (int j = 0; j < 2; ++j) x = fulcrum::test::rk4_step(qube, x, u, 1e-3);
    }
    CHECK(sim.y(N - 1, 0) == Approx(x(0)).margin(1e-10));
    // Without the loop (u = 0 recorded) the model falls.
    LoopModel open;
    e.u = Eigen::VectorXd::Zero(N);
    const SimulatedOutputs fall = simulate_outputs(qube, e, open);
    CHECK(std::abs(fall.y(N - 1, 1)) > 1.0);
}

TEST_CASE("an experiment with a bad field is refused naming it", "[identify]") {
    const Qube qube;
    SyntheticQube s;
    s.duration_s = 0.1;
    Experiment e = synthetic_qube(qube, s);
    e.u.resize(3);
    try {
        validate_model(qube, e, LoopModel{});
        FAIL("no error");
    } catch (const DimensionError& err) {
        CHECK(err.field() == "synthetic.u");
        CHECK_THAT(err.what(), Catch::Contains("3 input samples for 51 times"));
    }
}

TEST_CASE(
    "estimate_start_state: a run cut mid-motion, noisy, its start state recovered and the validation at the noise "
    "floor",
    "[identify]") {
    const Qube truth;
    SyntheticQube s;
    s.duration_s = 6.0;
    s.noise_rad = 0.002;
    s.seed = 11;
    const Experiment full = synthetic_qube(truth, s);
    // From 1 s on: the arm and the pendulum are moving there.
    const Eigen::Index k0 = 500, N = full.t.size() - k0;
    Experiment e;
    e.name = "cut";
    e.t = full.t.tail(N);
    e.u = full.u.tail(N);
    e.outputs = full.outputs;
    e.y = full.y.bottomRows(N);
    // The truth's state at the cut, by the generator's own steps (0.1 ms RK4).
    Eigen::VectorXd x(4);
    x << 0.0, fulcrum::kPi, 0.0, 0.0;
    for (Eigen::Index k = 0; k < k0; ++k)
        for (int j = 0; j < 20; ++j) x = fulcrum::test::rk4_step(truth, x, full.u(k), 1e-4);
    REQUIRE(std::abs(x(2)) > 0.05);  // really mid-motion
    e.x0 = start_state_from_data(truth, e, 0);
    const StartStateFit f = estimate_start_state(truth, e, LoopModel{});
    CHECK(f.cost < f.cost_start);
    CHECK(std::abs(f.x0(0) - x(0)) < 2e-3);
    CHECK(std::abs(wrap_pi(f.x0(1) - x(1))) < 2e-3);
    CHECK(std::abs(f.x0(2) - x(2)) < 0.02);
    CHECK(std::abs(f.x0(3) - x(3)) < 0.02);
    // From it the true model's validation is at the floor: noise variance plus the
    // quantization's q^2 / 12; from the data's own start it is worse.
    Experiment from_fit = e;
    from_fit.x0 = f.x0;
    const Validation v_fit = validate_model(truth, from_fit, LoopModel{});
    const Validation v_data = validate_model(truth, e, LoopModel{});
    for (int j = 0; j < 2; ++j) {
        const double q = truth.quantization_steps()(j);
        const double floor = 0.002 * 0.002 + q * q / 12.0;
        INFO("output " << j);
        CHECK(v_fit.outputs[static_cast<std::size_t>(j)].mse < 1.2 * floor);
        CHECK(v_fit.outputs[static_cast<std::size_t>(j)].mse > 0.8 * floor);
        CHECK(v_fit.outputs[static_cast<std::size_t>(j)].mse <= v_data.outputs[static_cast<std::size_t>(j)].mse);
    }
}

TEST_CASE("a validation leaves held rows out of its MSE and fits, and out of the start state it estimates",
          "[identify][held]") {
    const Qube truth;
    SyntheticQube s;
    s.duration_s = 4.0;
    const Experiment clean = synthetic_qube(truth, s);
    Experiment masked = clean, corrupt = clean;
    masked.held.assign(static_cast<std::size_t>(clean.t.size()), false);
    for (Eigen::Index k = 1; k < clean.t.size(); k += 25) {
        masked.held[static_cast<std::size_t>(k)] = true;
        masked.y.row(k).array() += 3.0;
        corrupt.y.row(k).array() += 3.0;
    }
    const Validation vc = validate_model(truth, clean, LoopModel{});
    const Validation vm = validate_model(truth, masked, LoopModel{});
    const Validation vx = validate_model(truth, corrupt, LoopModel{});
    for (std::size_t j = 0; j < 2; ++j) {
        // Reference: the clean validation's own series over the measured rows, the MSE here.
        const Eigen::Index c = static_cast<Eigen::Index>(j);
        double sum = 0;
        Eigen::Index rows = 0;
        for (Eigen::Index k = 0; k < clean.t.size(); ++k) {
            if (!masked.measured(k)) continue;
            const double d = vc.measured(k, c) - vc.simulated(k, c);
            sum += d * d;
            ++rows;
        }
        REQUIRE(rows == clean.t.size() - 80);  // rows 1, 26, ..., 1976: 80 held
        INFO(vm.outputs[j].output << ": MSE clean " << vc.outputs[j].mse << ", held " << vm.outputs[j].mse
                                  << ", unmarked " << vx.outputs[j].mse);
        CHECK(vm.outputs[j].mse == Approx(sum / static_cast<double>(rows)).epsilon(1e-12));
        CHECK(vx.outputs[j].mse > 100 * vm.outputs[j].mse);
        REQUIRE(vm.outputs[j].fit_percent.defined());
        CHECK(*vm.outputs[j].fit_percent.value > 99.0);
        // The measured series shows a held row as the row before it (what the rig repeated).
        CHECK(vm.measured(26, c) == vm.measured(25, c));
    }
    // The start state fitted to the first 0.2 s: the held rows' outputs do not move it.
    Experiment marked_clean = masked;
    marked_clean.y = clean.y;
    const StartStateFit a = estimate_start_state(truth, masked, LoopModel{}, {}, 0.2);
    const StartStateFit b = estimate_start_state(truth, marked_clean, LoopModel{}, {}, 0.2);
    CHECK(a.x0 == b.x0);
    CHECK(a.cost == b.cost);
    const StartStateFit x = estimate_start_state(truth, corrupt, LoopModel{}, {}, 0.2);
    CHECK(x.cost > 100 * a.cost);
}
