#include "core/runtime/sample_layout.hpp"

#include <catch2/catch.hpp>
#include <cmath>

using namespace fulcrum::core;

TEST_CASE("the sample layout is t, states, inputs, estimates, measurements, mode", "[layout]") {
    const SampleLayout l({{"x_c", "m"}, {"theta", "rad"}}, {{"u", "V"}}, {{"theta", "rad"}});
    CHECK(l.names() == std::vector<std::string>{"t", "x_c", "theta", "u", "x_c_hat", "theta_hat", "theta_meas", "mode"});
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
    l.pack(0.5, &x, u, xh, y, 2, row);
    CHECK(std::vector<double>(row, row + 8) == std::vector<double>{0.5, 1, 2, 3, 4, 5, 6, 2});
    l.pack(0.5, nullptr, u, xh, y, 2, row);  // a real rig: the true state is unknown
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
