#include <catch2/catch.hpp>

#include <cmath>

#include "support/plant_steps.hpp"
#include "core/control/errors.hpp"
#include "core/plants/furuta.hpp"
#include "core/plants/plant.hpp"
#include "core/plants/plant_registry.hpp"
#include "core/plants/qube.hpp"
#include "core/plants/seesaw.hpp"

using namespace fulcrum::core;
using Catch::Matchers::Contains;

using fulcrum::test::u1;
using fulcrum::test::rk4_step;

namespace {

struct Case {
    std::string label;
    std::unique_ptr<Plant> plant;
    Eigen::VectorXd x0;
};

// Every plant with its dissipation removed (dampings and back-EMF): u = 0 then conserves E.
std::vector<Case> conservative_cases() {
    std::vector<Case> cases;
    Eigen::VectorXd x(4);
    {
        // The seesaw is a saddle (its potential's Hessian has det = -(g m_c)^2): it falls. The
        // limits are moved out of the way so that the fall exchanges a lot of energy.
        auto s = std::make_unique<Seesaw>();
        for (const char* name : {"B_c", "B_sw", "K_m"}) s->set_parameter(name, 0.0);
        s->set_parameter("theta_lim", 1.5);
        s->set_parameter("x_lim", 100.0);
        x << 0.0, 0.02, 0.0, 0.0;
        cases.push_back({"seesaw", std::move(s), x});
        auto sd = std::make_unique<Seesaw>();
        for (const char* name : {"B_c", "B_sw", "K_m"}) sd->set_parameter(name, 0.0);
        sd->set_parameter("m_d", 0.02);  // with the disturbance mass's terms
        sd->set_parameter("theta_lim", 1.5);
        sd->set_parameter("x_lim", 100.0);
        x << -0.02 * 0.495 / 0.75, -0.02, 0.1, 0.0;  // near its balance point
        cases.push_back({"seesaw with m_d", std::move(sd), x});
    }
    {
        auto q = std::make_unique<Qube>();
        for (const char* name : {"b_r", "b_p", "k_m"}) q->set_parameter(name, 0.0);
        x << 0.0, 0.3, 2.0, -1.0;
        cases.push_back({"qube", std::move(q), x});
    }
    {
        auto f = std::make_unique<Furuta>();
        for (const char* name : {"B_eq", "B_p", "K_m"}) f->set_parameter(name, 0.0);
        x << 0.0, 0.3, 2.0, -1.0;
        cases.push_back({"furuta", std::move(f), x});
    }
    return cases;
}

}  // namespace

TEST_CASE("plants: energy is conserved without dissipation (RK4 at 1e-4 s)", "[plant][seesaw][qube][furuta]") {
    for (auto& c : conservative_cases()) {
        INFO(c.label);
        const Plant& p = *c.plant;
        const double seconds = (c.plant->id() == "seesaw") ? 2.0 : 5.0;
        const double lim = (c.plant->id() == "seesaw") ? dynamic_cast<const Seesaw&>(p).params().theta_lim : 10.0;
        Eigen::VectorXd x = c.x0;
        const double E0 = p.energy(x);
        double drift = 0.0, swing = 0.0, max_tilt = 0.0, max_cart = 0.0;
        const int steps = static_cast<int>(seconds / 1e-4);
        for (int k = 0; k < steps; ++k) {
            x = rk4_step(p, x, 0.0, 1e-4);
            drift = std::max(drift, std::abs(p.energy(x) - E0));
            swing = std::max(swing, std::abs(x(1) - c.x0(1)));
            max_tilt = std::max(max_tilt, std::abs(x(1)));
            max_cart = std::max(max_cart, std::abs(x(0)));
            if (std::abs(x(1)) > 1.2) break;  // the seesaw has fallen far enough
        }
        INFO("E0 = " << E0 << " J, max drift " << drift << " J, relative " << drift / std::abs(E0));
        INFO("max |x(1)| = " << max_tilt << ", max |x(0)| = " << max_cart);
        REQUIRE(max_tilt < lim);  // the seesaw never touched the (moved) ground
        if (c.plant->id() == "seesaw") REQUIRE(max_cart < 100.0);  // nor a stop
        CHECK(swing > 0.5);       // and it did move a lot
        CHECK(drift <= 1e-9 * std::abs(E0));
    }
}

TEST_CASE("plants: with dissipation and u = 0 the energy decreases monotonically", "[plant][seesaw][qube][furuta]") {
    std::vector<Case> cases;
    Eigen::VectorXd x(4);
    x << 0.0, 1e-3, 0.05, 0.0;
    cases.push_back({"seesaw", std::make_unique<Seesaw>(), x});
    x << 0.0, 2.5, 3.0, -2.0;
    cases.push_back({"qube", std::make_unique<Qube>(), x});
    auto f = std::make_unique<Furuta>();  // Listing 3.1 has no dampings: the back-EMF dissipates
    cases.push_back({"furuta", std::move(f), x});
    for (auto& c : cases) {
        INFO(c.label);
        const Plant& p = *c.plant;
        Eigen::VectorXd xk = c.x0;
        double E = p.energy(xk);
        const double E0 = E;
        const int steps = c.plant->id() == "seesaw" ? 10000 : 20000;  // 1 s (the seesaw falls), 2 s
        for (int k = 0; k < steps; ++k) {
            xk = rk4_step(p, xk, 0.0, 1e-4);
            if (c.plant->id() == "seesaw") REQUIRE(std::abs(xk(1)) < 0.2);  // clear of the ground
            const double En = p.energy(xk);
            REQUIRE(En <= E + 1e-12 * std::abs(E0));
            E = En;
        }
        CHECK(E < E0 - 1e-6 * std::abs(E0));
    }
}

TEST_CASE("make_plant builds the three rigs and names the known ids", "[plant]") {
    CHECK(plant_ids() == std::vector<std::string>{"seesaw", "qube", "furuta"});
    for (const auto& id : plant_ids()) {
        INFO(id);
        const auto p = make_plant(id);
        CHECK(p->id() == id);
        CHECK(p->n() == 4);
        CHECK(p->m() == 1);
        CHECK(p->state_names().size() == 4);
        CHECK(p->state_units().size() == 4);
        CHECK(p->quantization_steps().size() == 4);
        CHECK(p->measured_states().size() == 2);
        CHECK(p->operating_points().front() == "upright");
        for (const auto& op : p->operating_points()) {
            const Eigen::VectorXd x0 = p->operating_point(op);
            CHECK(p->derivatives(x0, u1(0.0)).norm() < 1e-12);  // an equilibrium
            const StateSpace lin = p->linearize(x0, u1(0.0));
            CHECK(lin.A.rows() == 4);
            CHECK(lin.C.rows() == 2);
        }
        CHECK_THROWS_AS(p->operating_point("sideways"), ValueError);
        for (const auto& par : p->parameters()) {
            INFO(par.name);
            CHECK(!par.unit.empty());
            CHECK(!par.description.empty());
            CHECK(std::isfinite(par.value));
        }
        try {
            p->set_parameter("nope", 1.0);
            FAIL("no throw");
        } catch (const ValueError& e) {
            CHECK(e.field() == "params.nope");
            CHECK_THAT(e.what(), Contains(p->parameters().front().name));
        }
        const std::string first = p->parameters().front().name;  // a mass in every plant
        for (double bad : {0.0, -1.0, std::nan(""), HUGE_VAL}) {
            try {
                p->set_parameter(first, bad);
                FAIL("no throw");
            } catch (const ValueError& e) {
                CHECK(e.field() == "params." + first);
            }
        }
    }
    try {
        make_plant("nope");
        FAIL("no throw");
    } catch (const ValueError& e) {
        CHECK(e.field() == "plant");
        CHECK_THAT(e.what(), Contains("seesaw, qube, furuta"));
    }
}

TEST_CASE("clone() gives an independent plant", "[plant]") {
    for (const auto& id : plant_ids()) {
        INFO(id);
        auto p = make_plant(id);
        const std::string name = p->parameters().front().name;
        const double before = p->parameters().front().value;
        const auto c = p->clone();
        CHECK(c->id() == id);
        p->set_parameter(name, 2.0 * before);
        CHECK(c->parameters().front().value == before);
        CHECK(p->parameters().front().value == 2.0 * before);
        const Eigen::VectorXd x0 = Eigen::VectorXd::Zero(4);
        CHECK((p->linearize(x0, u1(0.0)).A - c->linearize(x0, u1(0.0)).A).norm() > 0.0);
    }
}
