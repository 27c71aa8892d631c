// core/identify/grey_box.hpp on synthetic QUBE data with known parameters
// (tests/support/synthetic_qube.hpp): the truth recovered from guesses off by a factor 2-3,
// standard errors that cover it, the cost falling, unidentifiable sets and bad input named.
#include "core/identify/grey_box.hpp"

#include <catch2/catch.hpp>
#include <cmath>

#include "core/control/errors.hpp"
#include "core/plants/plant_registry.hpp"
#include "core/plants/qube.hpp"
#include "support/synthetic_qube.hpp"

using namespace fulcrum::core;
using fulcrum::test::synthetic_qube;
using fulcrum::test::SyntheticQube;

namespace {

// b_r, b_p and the motor constant k_m (with k_t tied to it: one constant in SI units), from
// guesses 2.5x, 0.4x and 2x the truth.
std::vector<ParameterGuess> three_guesses(const QubeParams& truth) {
    std::vector<ParameterGuess> g(3);
    g[0].name = "b_r";
    g[0].initial = 2.5 * truth.b_r;
    g[0].min = 1e-5;
    g[0].max = 0.1;
    g[1].name = "b_p";
    g[1].initial = 0.4 * truth.b_p;
    g[2].name = "k_m";
    g[2].initial = 2.0 * truth.k_m;
    g[2].tied = {"k_t"};
    return g;
}

double truth_of(const QubeParams& p, const std::string& name) {
    if (name == "b_r") return p.b_r;
    if (name == "b_p") return p.b_p;
    if (name == "k_m") return p.k_m;
    if (name == "J_r") return p.J_r;
    return NAN;
}

template <class F>
void expect_error(F&& f, const std::string& field, const std::string& words) {
    try {
        f();
        FAIL("no error");
    } catch (const Error& e) {
        CHECK(e.field() == field);
        CHECK_THAT(e.what(), Catch::Contains(words));
    }
}

}  // namespace

TEST_CASE(
    "noise-free synthetic QUBE data (encoder quantization only): b_r, b_p, k_m within 2 % from guesses off by 2-3x",
    "[identify]") {
    const Qube truth;
    const Experiment e = synthetic_qube(truth, SyntheticQube{});
    const Qube model;  // the same set: the fit starts from the guesses, not from it
    std::vector<int> seen;
    GreyBoxOptions o;
    o.on_iteration = [&](const GreyBoxIteration& it) {
        seen.push_back(it.iteration);
        return true;
    };
    const GreyBoxResult r = estimate_grey_box(model, {e}, LoopModel{}, three_guesses(truth.params()), o);
    INFO(r.termination);
    CHECK(r.converged);
    CHECK(r.identifiable);
    REQUIRE(r.parameters.size() == 3);
    for (const auto& p : r.parameters) {
        const double t = truth_of(truth.params(), p.name);
        INFO(p.name << " = " << p.value << " (truth " << t << ", guess " << p.initial << ")");
        CHECK(std::abs(p.value - t) <= 0.02 * t);
        REQUIRE(p.std_error.has_value());
        CHECK(*p.std_error > 0.0);
        CHECK(p.at_bound.empty());
        CHECK(p.log);
    }
    // The cost falls from the guesses to the quantization's floor: sigma near q / sqrt(12).
    REQUIRE(r.cost.size() >= 2);
    CHECK(r.cost.back() < 1e-3 * r.cost.front());
    for (std::size_t i = 1; i < r.cost.size(); ++i) CHECK(r.cost[i] <= r.cost[i - 1]);
    const double q = truth.quantization_steps()(0);
    CHECK(r.sigma == Approx(q / std::sqrt(12.0)).epsilon(0.25));
    CHECK(r.residuals == 2 * e.t.size());
    CHECK(r.unknowns == 3 + 4);
    CHECK(r.ssr == Approx(2.0 * r.cost.back()).epsilon(1e-9));
    CHECK(seen.size() == static_cast<std::size_t>(r.iterations) + 1);
    // The correlation matrix: unit diagonal, symmetric, within [-1, 1].
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
            CHECK(std::abs(r.correlation(i, j)) <= 1.0 + 1e-12);
            CHECK(r.correlation(i, j) == Approx(r.correlation(j, i)));
        }
    CHECK(r.correlation(0, 0) == Approx(1.0));
    // The estimated start: hanging at rest.
    REQUIRE(r.x0.size() == 1);
    CHECK(r.x0[0](1) == Approx(fulcrum::kPi).margin(2e-3));
    CHECK(std::abs(r.x0[0](2)) < 0.05);
}

TEST_CASE("with sensor noise, the truth is within two reported standard errors in most of 20 noise seeds",
          "[identify]") {
    const Qube truth;
    const auto guesses = three_guesses(truth.params());
    std::vector<int> covered(3, 0);
    std::vector<std::vector<double>> estimates(3);
    std::vector<double> se_sum(3, 0.0);
    constexpr int kSeeds = 20;
    for (int seed = 1; seed <= kSeeds; ++seed) {
        SyntheticQube s;
        s.noise_rad = 0.003;  // about 1 count
        s.seed = static_cast<std::uint64_t>(seed);
        const GreyBoxResult r = estimate_grey_box(Qube(), {synthetic_qube(truth, s)}, LoopModel{}, guesses);
        REQUIRE(r.identifiable);
        for (std::size_t i = 0; i < 3; ++i) {
            const auto& p = r.parameters[i];
            REQUIRE(p.std_error.has_value());
            const double t = truth_of(truth.params(), p.name);
            if (std::abs(p.value - t) <= 2.0 * *p.std_error) ++covered[i];
            estimates[i].push_back(p.value);
            se_sum[i] += *p.std_error;
        }
    }
    for (std::size_t i = 0; i < 3; ++i) {
        INFO(guesses[i].name << ": covered in " << covered[i] << " of " << kSeeds);
        // 95 % nominal; 17 of 20 or more happens with probability 0.98 when the errors are right.
        CHECK(covered[i] >= 17);
        // The reported standard error matches the spread over the seeds (within a factor 1.6:
        // 20 samples estimate a standard deviation to about +-16 %).
        double mean = 0, var = 0;
        for (double v : estimates[i]) mean += v / kSeeds;
        for (double v : estimates[i]) var += (v - mean) * (v - mean) / (kSeeds - 1);
        const double ratio = std::sqrt(var) / (se_sum[i] / kSeeds);
        INFO("spread / reported standard error " << ratio);
        CHECK(ratio > 1.0 / 1.6);
        CHECK(ratio < 1.6);
    }
}

TEST_CASE("b_r with k_m (k_t not tied) cannot be told apart: reported as a trade-off, no standard errors",
          "[identify]") {
    // tau = k_t u / R_m - (b_r + k_t k_m / R_m) arm_dot: only the sum of b_r and k_t k_m / R_m shows.
    const Qube truth;
    const Experiment e = synthetic_qube(truth, SyntheticQube{});
    std::vector<ParameterGuess> g(2);
    g[0].name = "b_r";
    g[0].initial = 2 * truth.params().b_r;
    g[1].name = "k_m";
    g[1].initial = 0.5 * truth.params().k_m;
    const GreyBoxResult r = estimate_grey_box(Qube(), {e}, LoopModel{}, g);
    CHECK_FALSE(r.identifiable);
    CHECK_THAT(r.not_identifiable, Catch::Contains("b_r and k_m trade off"));
    for (const auto& p : r.parameters) CHECK_FALSE(p.std_error.has_value());
}

TEST_CASE("a parameter the data do not reach is reported, and a bound that holds the estimate is flagged",
          "[identify]") {
    const Qube truth;
    const Experiment e = synthetic_qube(truth, SyntheticQube{});
    SECTION("the dead zone is not in the smooth model") {
        std::vector<ParameterGuess> g(2);
        g[0].name = "b_r";
        g[0].initial = 0.002;
        g[1].name = "dead_zone_pos_v";
        g[1].initial = 0.1;
        const GreyBoxResult r = estimate_grey_box(Qube(), {e}, LoopModel{}, g);
        CHECK_FALSE(r.identifiable);
        CHECK_THAT(r.not_identifiable, Catch::Contains("do not depend on dead_zone_pos_v"));
    }
    SECTION("an upper bound below the truth") {
        std::vector<ParameterGuess> g(1);
        g[0].name = "b_r";
        g[0].initial = 0.001;
        g[0].max = 0.002;  // the truth is 0.0027
        const GreyBoxResult r = estimate_grey_box(Qube(), {e}, LoopModel{}, g);
        CHECK(r.parameters[0].at_bound == "max");
        CHECK(r.parameters[0].value == Approx(0.002).epsilon(1e-5));
        CHECK_FALSE(r.parameters[0].std_error.has_value());
        REQUIRE_FALSE(r.warnings.empty());
        CHECK_THAT(r.warnings.back(), Catch::Contains("b_r ended at its upper bound 0.002"));
    }
}

TEST_CASE("cancelling after the second iteration returns the estimate so far, marked cancelled", "[identify]") {
    const Qube truth;
    GreyBoxOptions o;
    o.on_iteration = [](const GreyBoxIteration& it) { return it.iteration < 2; };
    const GreyBoxResult r = estimate_grey_box(Qube(), {synthetic_qube(truth, SyntheticQube{})}, LoopModel{},
                                              three_guesses(truth.params()), o);
    CHECK(r.cancelled);
    CHECK_FALSE(r.converged);
    CHECK(r.iterations == 2);
}

TEST_CASE("bad estimation input is refused naming the field", "[identify]") {
    const Qube truth;
    SyntheticQube s;
    s.duration_s = 1.0;
    const Experiment e = synthetic_qube(truth, s);
    const auto one = [](std::string name, double initial, double min = -INFINITY, double max = INFINITY) {
        ParameterGuess g;
        g.name = std::move(name);
        g.initial = initial;
        g.min = min;
        g.max = max;
        return std::vector<ParameterGuess>{g};
    };
    expect_error([&] { estimate_grey_box(Qube(), {e}, LoopModel{}, one("b_x", 1.0)); }, "estimate.b_x", "known: L_r");
    expect_error([&] { estimate_grey_box(Qube(), {e}, LoopModel{}, one("b_r", 0.5, 1e-5, 0.1)); },
                 "estimate.b_r.initial", "outside its bounds [1e-05, 0.1]");
    expect_error([&] { estimate_grey_box(Qube(), {e}, LoopModel{}, one("b_r", 0.01, 0.1, 0.01)); }, "estimate.b_r",
                 "min must be below max");
    expect_error([&] { estimate_grey_box(Qube(), {e}, LoopModel{}, one("R_m", -1.0)); }, "estimate.R_m.initial", "R_m");
    expect_error([&] { estimate_grey_box(Qube(), {e}, LoopModel{}, {}); }, "estimate", "nothing to estimate");
    Experiment back = e;
    back.t(10) = back.t(8);
    expect_error([&] { estimate_grey_box(Qube(), {back}, LoopModel{}, one("b_r", 0.01)); }, "synthetic.t",
                 "not increasing at sample 10");
    Experiment nan = e;
    nan.y(5, 1) = NAN;
    expect_error([&] { estimate_grey_box(Qube(), {nan}, LoopModel{}, one("b_r", 0.01)); }, "synthetic.y",
                 "output 1 at sample 5");
    expect_error([&] { estimate_grey_box(*make_plant("seesaw", "default"), {e}, LoopModel{}, one("B_c", 5.0)); },
                 "plant", "seesaw");
}

namespace {

// Rows 2, 39, 76, ...: held (not measured), their outputs corrupted by +3 rad when `corrupt`.
Experiment with_held_rows(Experiment e, bool mark, bool corrupt) {
    e.held.assign(static_cast<std::size_t>(e.t.size()), false);
    for (Eigen::Index k = 2; k < e.t.size(); k += 37) {
        if (corrupt) e.y.row(k).array() += 3.0;
        e.held[static_cast<std::size_t>(k)] = mark;
    }
    if (!mark) e.held.clear();
    return e;
}

}  // namespace

TEST_CASE(
    "held rows are not fitted: corrupted and marked held, the estimate is the clean data's, and unmarked it is not",
    "[identify][held]") {
    // Exact data: the truth's RK4 at 0.1 ms, not quantized, and the model at the same step,
    // so the truth fits every measured row and the estimate is the truth wherever the held
    // rows' outputs are.
    const Qube truth;
    SyntheticQube s;
    s.duration_s = 2.0;
    s.quantize = false;
    const Experiment clean = synthetic_qube(truth, s);
    const Experiment masked = with_held_rows(clean, true, true);
    const Experiment corrupt = with_held_rows(clean, false, true);
    const Eigen::Index held = clean.t.size() - masked.measured_rows();
    REQUIRE(held == 27);  // rows 2 .. 964 in steps of 37, of 1001
    // The start state read from the data leaves the held row 2 (in its 20-sample window) out.
    const Experiment clean_marked = with_held_rows(clean, true, false);
    CHECK(start_state_from_data(truth, masked, 0) == start_state_from_data(truth, clean_marked, 0));
    CHECK(start_state_from_data(truth, corrupt, 0) != start_state_from_data(truth, clean_marked, 0));
    GreyBoxOptions o;
    o.simulation.max_step_s = 1e-4;
    const Qube model;
    const auto fit = [&](Experiment e) {
        e.x0 = start_state_from_data(truth, e, 0);
        return estimate_grey_box(model, {e}, LoopModel{}, three_guesses(truth.params()), o);
    };
    const GreyBoxResult a = fit(clean), b = fit(masked), c = fit(corrupt);
    INFO(a.termination << " / " << b.termination << " / " << c.termination);
    REQUIRE(a.parameters.size() == 3);
    REQUIRE(b.parameters.size() == 3);
    REQUIRE(c.parameters.size() == 3);
    double worst_clean = 0, worst_corrupt = 0;
    for (std::size_t j = 0; j < 3; ++j) {
        const double t = truth_of(truth.params(), a.parameters[j].name);
        INFO(a.parameters[j].name << ": clean " << a.parameters[j].value << ", held " << b.parameters[j].value
                                  << ", unmarked " << c.parameters[j].value << ", truth " << t);
        CHECK(std::abs(a.parameters[j].value - t) <= 1e-8 * t);
        CHECK(std::abs(b.parameters[j].value - a.parameters[j].value) <= 1e-8 * t);
        worst_clean = std::max(worst_clean, std::abs(b.parameters[j].value / a.parameters[j].value - 1));
        worst_corrupt = std::max(worst_corrupt, std::abs(c.parameters[j].value / a.parameters[j].value - 1));
    }
    WARN("largest relative difference from the clean estimate: held " << worst_clean << ", unmarked " << worst_corrupt);
    CHECK(worst_corrupt > 1e-3);  // the same corrupted rows, fitted, move the estimate
    // The held rows are not residuals: 2 outputs a measured row.
    CHECK(a.residuals == 2 * clean.t.size());
    CHECK(b.residuals == a.residuals - 2 * held);
    CHECK(c.residuals == a.residuals);
}

TEST_CASE("an experiment whose rows are held but one is refused, naming its held field", "[identify][held]") {
    const Qube truth;
    SyntheticQube s;
    s.duration_s = 0.1;
    Experiment e = synthetic_qube(truth, s);
    e.held.assign(static_cast<std::size_t>(e.t.size()), true);
    e.held[3] = false;
    expect_error([&] { check_experiment(e, 4, LoopModel{}); }, "synthetic.held", "1 of its 51 samples were measured");
    e.held.resize(10);
    expect_error([&] { check_experiment(e, 4, LoopModel{}); }, "synthetic.held", "10 held marks for 51 samples");
}
