#include <catch2/catch.hpp>

#include <limits>

#include "core/control/errors.hpp"
#include "core/control/state_space.hpp"

using namespace fulcrum::core;
using Catch::Matchers::Contains;

TEST_CASE("StateSpace defaults C = I and D = 0 and knows its sizes", "[state_space]") {
    const StateSpace s(Eigen::MatrixXd::Identity(3, 3), Eigen::MatrixXd::Ones(3, 2));
    CHECK(s.n() == 3);
    CHECK(s.m() == 2);
    CHECK(s.p() == 3);
    CHECK(s.C.isIdentity());
    CHECK(s.D.rows() == 3);
    CHECK(s.D.cols() == 2);
    CHECK(s.D.isZero());
    CHECK_FALSE(s.is_discrete());
    CHECK(StateSpace(Eigen::MatrixXd::Identity(1, 1), Eigen::MatrixXd::Ones(1, 1), {}, {}, 0.01).is_discrete());
}

TEST_CASE("StateSpace errors name the matrix and the expected shape", "[state_space][errors]") {
    const Eigen::MatrixXd I2 = Eigen::MatrixXd::Identity(2, 2);
    auto expect = [](auto&& make, const std::string& field, const std::string& phrase) {
        try {
            make();
            FAIL("no error");
        } catch (const Error& e) {
            CHECK(e.field() == field);
            CHECK_THAT(e.what(), Contains(phrase));
        }
    };
    expect([&] { StateSpace(Eigen::MatrixXd::Ones(2, 3), Eigen::MatrixXd::Ones(2, 1)); }, "A", "square");
    expect([&] { StateSpace(Eigen::MatrixXd(), Eigen::MatrixXd::Ones(2, 1)); }, "A", "non-empty");
    expect([&] { StateSpace(I2, Eigen::MatrixXd::Ones(3, 1)); }, "B", "2 rows");
    expect([&] { StateSpace(I2, Eigen::MatrixXd::Ones(2, 0)); }, "B", "at least one column");
    expect([&] { StateSpace(I2, Eigen::MatrixXd::Ones(2, 1), Eigen::MatrixXd::Ones(1, 3)); }, "C", "2 columns");
    expect([&] { StateSpace(I2, Eigen::MatrixXd::Ones(2, 1), Eigen::MatrixXd::Ones(1, 2), Eigen::MatrixXd::Ones(2, 1)); },
           "D", "1x1");
    expect([&] { StateSpace(I2, Eigen::MatrixXd::Ones(2, 1), {}, {}, -1.0); }, "Ts", "Ts must be 0");
    expect([&] { StateSpace(I2, Eigen::MatrixXd::Ones(2, 1), {}, {}, std::numeric_limits<double>::quiet_NaN()); }, "Ts",
           "Ts must be 0");
    Eigen::MatrixXd Binf = Eigen::MatrixXd::Ones(2, 1);
    Binf(1, 0) = std::numeric_limits<double>::infinity();
    expect([&] { StateSpace(I2, Binf); }, "B", "B(2, 1) is infinite");
}
