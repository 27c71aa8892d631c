#include <catch2/catch.hpp>

#include <chrono>

#include "requests/design.hpp"
#include "requests/limits.hpp"
#include "requests/run_request.hpp"

using fulcrum::requests::Limits;
using fulcrum::requests::RequestError;
using nlohmann::json;
using Catch::Matchers::Contains;

namespace {

// A chain of n integrators: x_i' = x_{i+1}, x_n' = u. Controllable for every n.
json chain_model(std::size_t n) {
    json A = json::array(), B = json::array();
    for (std::size_t i = 0; i < n; ++i) {
        json row = json::array();
        for (std::size_t k = 0; k < n; ++k) row.push_back(k == i + 1 ? 1.0 : 0.0);
        A.push_back(row);
        B.push_back({i + 1 == n ? 1.0 : 0.0});
    }
    return {{"A", A}, {"B", B}};
}

json chain_lqr(std::size_t n) { return {{"model", chain_model(n)}, {"Q_diag", json(std::vector<double>(n, 1.0))}, {"R", 1}}; }

template <class F>
RequestError refusal(F&& f) {
    try {
        f();
    } catch (const RequestError& e) {
        return e;
    }
    FAIL("no RequestError");
    return RequestError("", "", "");
}

}  // namespace

TEST_CASE("a 300-state model is refused before any numerics, in well under a millisecond", "[limits]") {
    const json spec = chain_lqr(300);
    // The first exception a process throws pays for loading the unwind tables (a few hundred
    // us, once): timed after that, per request, over 100 requests.
    const RequestError e = refusal([&] { (void)fulcrum::requests::design(spec); });
    CHECK(e.field() == "model.A");
    CHECK(e.kind() == "too_large");
    CHECK_THAT(e.what(), Contains("model.A has 300 states; at most 50 are accepted (limit max_states)"));
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < 100; ++i) (void)refusal([&] { (void)fulcrum::requests::design(spec); });
    const double us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count() / 100;
    WARN("300-state design refused in " << us << " us");
    CHECK(us < 100.0);

    const RequestError c = refusal([&] { (void)fulcrum::requests::c2d({{"model", chain_model(300)}, {"Ts", 0.01}}); });
    CHECK(c.field() == "model.A");
    CHECK(c.kind() == "too_large");
}

TEST_CASE("max_states: 50 by default, the caller's otherwise, for every user-given matrix", "[limits]") {
    CHECK(Limits{}.max_states == 50);
    CHECK(refusal([&] { (void)fulcrum::requests::design(chain_lqr(51)); }).kind() == "too_large");
    const Limits three{3};
    CHECK_NOTHROW(fulcrum::requests::design(chain_lqr(3), three));
    const RequestError e = refusal([&] { (void)fulcrum::requests::design(chain_lqr(4), three); });
    CHECK(e.field() == "model.A");
    CHECK_THAT(e.what(), Contains("has 4 states; at most 3"));
    CHECK(refusal([&] { (void)fulcrum::requests::c2d({{"model", chain_model(4)}, {"Ts", 0.1}}, three); }).kind() ==
          "too_large");

    // The other matrices and lists of a request: a weight far larger than the model is refused
    // by its size before it is read.
    json q = chain_lqr(2);
    q.erase("Q_diag");
    q["Q"] = json::array();
    for (int i = 0; i < 60; ++i) q["Q"].push_back(json(std::vector<double>(60, 0.0)));
    const RequestError qe = refusal([&] { (void)fulcrum::requests::design(q); });
    CHECK(qe.field() == "Q");
    CHECK(qe.kind() == "too_large");
    json d = chain_lqr(2);
    d["Q_diag"] = std::vector<double>(1000, 1.0);
    CHECK(refusal([&] { (void)fulcrum::requests::design(d); }).kind() == "too_large");
    json p = {{"model", chain_model(2)}, {"poles", std::vector<double>(1000, -1.0)}};
    CHECK(refusal([&] { (void)fulcrum::requests::design(p); }).field() == "poles");
    json b = chain_lqr(2);
    b["model"]["B"] = {std::vector<double>(60, 1.0), std::vector<double>(60, 1.0)};
    CHECK(refusal([&] { (void)fulcrum::requests::design(b); }).field() == "model.B");
}

TEST_CASE("prepare_run takes Limits for the matrices of a designed controller", "[limits]") {
    json spec = {{"plant", "seesaw"}, {"controller", {{"method", "lqr"}, {"R", 10}}}};
    spec["controller"]["Q"] = json::array();
    for (int i = 0; i < 60; ++i) spec["controller"]["Q"].push_back(json(std::vector<double>(60, 0.0)));
    const RequestError e = refusal([&] { (void)fulcrum::requests::prepare_run(spec); });
    CHECK(e.field() == "controller.Q");
    CHECK(e.kind() == "too_large");
    // The plant's own linearization is not the user's: a limit below its 4 states still runs.
    json ok = {{"plant", "seesaw"}, {"controller", {{"method", "lqr"}, {"Q_diag", {2000, 6000, 0, 0}}, {"R", 10}}}};
    CHECK_NOTHROW(fulcrum::requests::prepare_run(ok, Limits{2}));
}
