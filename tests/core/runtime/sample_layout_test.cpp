#include "core/runtime/sample_layout.hpp"

#include <catch2/catch.hpp>
#include <cmath>

using namespace fulcrum::core;

TEST_CASE("the sample layout is t, states, inputs, estimates, measurements, mode", "[layout]") {
    const SampleLayout l({{"x_c", "m"}, {"theta", "rad"}}, {{"u", "V"}}, {{"theta", "rad"}});
    CHECK(l.names() ==
          std::vector<std::string>{"t", "x_c", "theta", "u", "x_c_hat", "theta_hat", "theta_meas", "mode"});
    CHECK(l.width() == 8);
    CHECK(l.state_col(1) == 2);
    CHECK(l.input_col(0) == 3);
    CHECK(l.estimate_col(0) == 4);
    CHECK(l.measurement_col(0) == 6);
    CHECK(l.mode_col() == 7);
    CHECK(l.columns()[3].unit == "V");
    CHECK(l.columns()[0].format == ColumnFormat::fixed_us);
    CHECK(l.columns()[7].format == ColumnFormat::integer);
    CHECK(l.find("theta_meas") == 6);
    CHECK(l.find("nope") == -1);
    Eigen::VectorXd x(2), u(1), xh(2), y(1);
    x << 1, 2;
    u << 3;
    xh << 4, 5;
    y << 6;
    double row[8];
    l.pack(0.5, &x, u, xh, y, 2, false, row);
    CHECK(std::vector<double>(row, row + 8) == std::vector<double>{0.5, 1, 2, 3, 4, 5, 6, 2});
    l.pack(0.5, nullptr, u, xh, y, 2, false, row);  // a real rig: the true state is unknown
    CHECK(std::isnan(row[1]));
    CHECK(std::isnan(row[2]));
}

TEST_CASE("a layout read back from stored names equals the one it was written with", "[layout]") {
    const SampleLayout l({{"arm", "rad"}, {"pendulum", "rad"}, {"arm_dot", "rad/s"}, {"pendulum_dot", "rad/s"}},
                         {{"u", "V"}}, {{"arm", "rad"}, {"pendulum", "rad"}});
    const SampleLayout back = SampleLayout::from_names(l.names());
    CHECK(back.matches(l.names()));
    CHECK(back.n() == 4);
    CHECK(back.m() == 1);
    CHECK(back.p() == 2);
    CHECK_THROWS_AS(SampleLayout::from_names({"t", "a", "u", "a_hat", "b", "mode"}), std::invalid_argument);
    CHECK_THROWS_AS(SampleLayout::from_names({"x", "mode"}), std::invalid_argument);
}

TEST_CASE("a hardware rig's layout ends with held after mode: 1 for a row not measured, 0 for a measured one",
          "[layout][held]") {
    const SampleLayout plain({{"x_c", "m"}, {"theta", "rad"}}, {{"u", "V"}}, {{"theta", "rad"}});
    CHECK_FALSE(plain.has_held());
    CHECK_THROWS_AS(plain.held_col(), std::logic_error);
    const SampleLayout l({{"x_c", "m"}, {"theta", "rad"}}, {{"u", "V"}}, {{"theta", "rad"}}, true);
    CHECK(l.names() ==
          std::vector<std::string>{"t", "x_c", "theta", "u", "x_c_hat", "theta_hat", "theta_meas", "mode", "held"});
    CHECK(l.has_held());
    CHECK(l.width() == 9);
    CHECK(l.mode_col() == 7);
    CHECK(l.held_col() == 8);
    CHECK(l.measurement_col(0) == 6);
    const Column& h = l.columns()[8];
    CHECK(h.role == ColumnRole::held);
    CHECK(std::string(to_string(h.role)) == "held");
    CHECK(h.unit.empty());
    CHECK(h.format == ColumnFormat::integer);
    CHECK(plain.with_held().names() == l.names());
    CHECK(l.with_held().width() == 9);  // once
    Eigen::VectorXd x(2), u(1), xh(2), y(1);
    x << 1, 2;
    u << 3;
    xh << 4, 5;
    y << 6;
    double row[9];
    l.pack(0.5, &x, u, xh, y, 1, true, row);
    CHECK(std::vector<double>(row, row + 9) == std::vector<double>{0.5, 1, 2, 3, 4, 5, 6, 1, 1});
    l.pack(0.5, &x, u, xh, y, 0, false, row);
    CHECK(row[7] == 0);
    CHECK(row[8] == 0);
    // A layout without the column writes its 8 cells and no more.
    double narrow[9] = {0, 0, 0, 0, 0, 0, 0, 0, -7};
    plain.pack(0.5, &x, u, xh, y, 1, true, narrow);
    CHECK(narrow[7] == 1);
    CHECK(narrow[8] == -7);
}

TEST_CASE("stored names with and without the trailing held column read back as their layouts", "[layout][held]") {
    const SampleLayout l({{"arm", "rad"}, {"pendulum", "rad"}, {"arm_dot", "rad/s"}, {"pendulum_dot", "rad/s"}},
                         {{"u", "V"}}, {{"arm", "rad"}, {"pendulum", "rad"}}, true);
    const SampleLayout back = SampleLayout::from_names(l.names());
    CHECK(back.has_held());
    CHECK(back.matches(l.names()));
    CHECK(back.held_col() == 13);  // t, 4 states, u, 4 estimates, 2 measurements, mode, held
    CHECK(back.mode_col() == 12);
    CHECK(back.p() == 2);
    std::vector<std::string> units;
    for (const auto& c : l.columns()) units.push_back(c.unit);
    CHECK(SampleLayout::from_names(l.names(), units).columns()[13].role == ColumnRole::held);
    // An old run's columns (no held) load as they always did.
    std::vector<std::string> old = l.names();
    old.pop_back();
    const SampleLayout was = SampleLayout::from_names(old);
    CHECK_FALSE(was.has_held());
    CHECK(was.mode_col() == 12);
    CHECK(was.width() == 13);
    // held anywhere but after mode is not the layout.
    CHECK_THROWS_AS(SampleLayout::from_names({"t", "a", "u", "a_hat", "a_meas", "held", "mode"}),
                    std::invalid_argument);
    CHECK_THROWS_AS(SampleLayout::from_names({"t", "a", "u", "a_hat", "a_meas", "mode", "held", "held"}),
                    std::invalid_argument);
}
