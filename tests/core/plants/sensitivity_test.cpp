// Plant::derivatives_sensitive (core/plants/plant.hpp), the identification model of the rotary
// plants: its value is derivatives(), its derivative along each parameter is the central
// difference of derivatives() after set_parameter, and along the state it is linearize()'s A.
#include <catch2/catch.hpp>
#include <cmath>

#include "core/control/errors.hpp"
#include "core/plants/plant_registry.hpp"
#include "support/plant_steps.hpp"

using namespace fulcrum::core;
using fulcrum::test::u1;

TEST_CASE("the sensitivity model of each rotary plant is its model, differentiated in every parameter and state",
          "[plants][sensitivity]") {
    for (const std::string id : {"qube", "furuta"}) {
        INFO(id);
        const auto plant = make_plant(id, "default");
        REQUIRE(plant->sensitivity_unsupported().empty());
        const auto params = plant->parameters();
        const int P = static_cast<int>(params.size());
        const int n = static_cast<int>(plant->n());
        const int D = P + n;
        REQUIRE(D <= 32);
        // A state away from the operating points, so every term (sin, cos, the velocities) acts.
        Eigen::VectorXd x(4);
        x << 0.3, 0.7, -1.1, 2.3;
        const double u = 1.7;
        // Direction j < P: parameter j; then the states. D may exceed kMaxSensitivities: two passes.
        Eigen::MatrixXd ad(n, D);
        Eigen::VectorXd value(n);
        for (int first = 0; first < D; first += kMaxSensitivities) {
            const int width = std::min(kMaxSensitivities, D - first);
            std::vector<Sensitivity> theta, xs(4), dx(4);
            for (int j = 0; j < P; ++j) {
                Sensitivity t(params[static_cast<std::size_t>(j)].value);
                t.derivatives().setZero(width);
                if (j >= first && j < first + width) t.derivatives()(j - first) = 1.0;
                theta.push_back(t);
            }
            for (int i = 0; i < n; ++i) {
                xs[static_cast<std::size_t>(i)] = Sensitivity(x(i));
                xs[static_cast<std::size_t>(i)].derivatives().setZero(width);
                if (P + i >= first && P + i < first + width) xs[static_cast<std::size_t>(i)].derivatives()(P + i - first) = 1.0;
            }
            Sensitivity us(u);
            us.derivatives().setZero(width);
            plant->derivatives_sensitive(xs.data(), us, theta.data(), dx.data());
            for (int i = 0; i < n; ++i) {
                value(i) = dx[static_cast<std::size_t>(i)].value();
                for (int c = 0; c < width; ++c) ad(i, first + c) = dx[static_cast<std::size_t>(i)].derivatives()(c);
            }
        }
        const Eigen::VectorXd f = plant->derivatives(x, u1(u));
        for (int i = 0; i < n; ++i) CHECK(value(i) == Approx(f(i)).epsilon(1e-14).margin(1e-14));

        for (int j = 0; j < P; ++j) {
            const auto& p = params[static_cast<std::size_t>(j)];
            INFO(p.name);
            const double h = std::max(std::abs(p.value), 1e-3) * 1e-6;
            auto up = plant->clone(), down = plant->clone();
            Eigen::VectorXd fd(n);
            bool differentiable = true;
            try {
                up->set_parameter(p.name, p.value + h);
                down->set_parameter(p.name, p.value - h);
                fd = (up->derivatives(x, u1(u)) - down->derivatives(x, u1(u))) / (2 * h);
            } catch (const Error&) {
                // A field at the edge of its domain (an edge at 0): one side; a whole-number field
                // (a flag, a duty count) belongs to the input path, not to derivatives(): 0.
                differentiable = false;
                auto side = plant->clone();
                try {
                    side->set_parameter(p.name, p.value + h);
                    fd = (side->derivatives(x, u1(u)) - f) / h;
                } catch (const Error&) {
                    fd.setZero();
                }
            }
            for (int i = 0; i < n; ++i) {
                const double scale = std::max(1.0, std::abs(fd(i)));
                CHECK(ad(i, j) == Approx(fd(i)).margin((differentiable ? 1e-6 : 1e-4) * scale));
            }
        }
        const auto lin = plant->linearize(x, u1(u));
        for (int i = 0; i < n; ++i)
            for (int c = 0; c < n; ++c) CHECK(ad(i, P + c) == Approx(lin.A(i, c)).epsilon(1e-12).margin(1e-12));
    }
}

TEST_CASE("a plant without a sensitivity model says why, naming the plant", "[plants][sensitivity]") {
    const auto seesaw = make_plant("seesaw", "default");
    CHECK_FALSE(seesaw->sensitivity_unsupported().empty());
    std::vector<Sensitivity> x(4), dx(4), theta(seesaw->parameters().size());
    try {
        seesaw->derivatives_sensitive(x.data(), Sensitivity(0.0), theta.data(), dx.data());
        FAIL("no error");
    } catch (const ValueError& e) {
        CHECK(e.field() == "plant");
        CHECK_THAT(e.what(), Catch::Contains("seesaw"));
    }
}
