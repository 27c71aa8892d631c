#include <catch2/catch.hpp>

#include <cstdio>
#include <fstream>
#include <string>

#include "support/run_cli.hpp"
#include "support/seed_values.hpp"

using fulcrum::test::run_cli;
using fulcrum::test::run_cli_spec;
using fulcrum::test::seed_values;
using nlohmann::json;
using Catch::Matchers::Contains;

namespace {
json lqr1_run() {
    const auto& s = seed_values()["seesaw"];
    return {{"plant", "seesaw"}, {"duration_s", 20}, {"dt_s", 0.001}, {"x0", s["initial_state"]},
            {"controller", {{"method", "lqr"}, {"Q_diag", {2000, 6000, 0, 0}}, {"R", 10}}},
            {"actuator", {{"saturation_v", 6}}}};
}
}  // namespace

TEST_CASE("fulcrum simulate --csv writes 20,001 rows for 20 s at 1 ms, fulcrum metrics on it agrees", "[cli]") {
    const std::string csv = "/tmp/fulcrum-cli-simulate-test.csv";
    std::remove(csv.c_str());
    const std::string spec_path = "/tmp/fulcrum-cli-simulate-test.json";
    std::ofstream(spec_path) << lqr1_run().dump();
    const auto r = run_cli("simulate " + spec_path + " --csv " + csv);
    INFO(r.out);
    REQUIRE(r.exit_code == 0);
    CHECK(r.json["samples"] == 20001);
    CHECK(r.json["csv"]["rows"] == 20001);
    const double tb = r.json["metrics"]["balance_time_s"];
    CHECK(tb < 5.0);
    CHECK(r.json["metrics"]["deviation_index"].get<double>() < 0.02);

    std::ifstream in(csv);
    std::string header, line;
    std::getline(in, header);
    // Each column says its unit (the seesaw's states in m, rad, m/s, rad/s; u in V).
    CHECK(header.rfind("t_s,x_c_m,theta_rad,x_c_dot_m_per_s,theta_dot_rad_per_s,u_V", 0) == 0);
    std::size_t rows = 0;
    while (std::getline(in, line)) ++rows;
    CHECK(rows == 20001);

    // The CSV scores the same in fulcrum metrics as in the run itself.
    const auto m = run_cli("metrics --csv " + csv + " --signal theta");
    INFO(m.out);
    REQUIRE(m.exit_code == 0);
    CHECK(m.json["balance_time_s"].get<double>() == Approx(tb).margin(1e-9));
    CHECK(m.json["deviation_index"].get<double>() ==
          Approx(r.json["metrics"]["deviation_index"].get<double>()).epsilon(1e-6));
    std::remove(csv.c_str());
    std::remove(spec_path.c_str());
}

TEST_CASE("fulcrum simulate errors: bad spec fields and an unwritable CSV path, exit 2", "[cli][errors]") {
    json spec = lqr1_run();
    spec["dt_s"] = 0.5;
    auto r = run_cli_spec("simulate", spec);
    CHECK(r.exit_code == 2);
    CHECK(r.json["field"] == "dt_s");
    spec = lqr1_run();
    spec["x0"] = {0, 0};
    r = run_cli_spec("simulate", spec);
    CHECK(r.exit_code == 2);
    CHECK(r.json["field"] == "x0");
    const std::string spec_path = "/tmp/fulcrum-cli-simulate-bad.json";
    std::ofstream(spec_path) << lqr1_run().dump();
    r = run_cli("simulate " + spec_path + " --csv /nonexistent/dir/out.csv");
    CHECK(r.exit_code == 2);
    CHECK(r.json["field"] == "--csv");
    CHECK_THAT(r.json.value("error", ""), Contains("cannot write"));
    std::remove(spec_path.c_str());
}
