// `fulcrum identify SPEC.json`: seed 000's model validation end to end on an imported CSV
// (closed loop, the seed's trial-and-error K), and its errors.
//
// Seed 000 has no measured data to ship, so the "measurement" is a simulated run of the
// seesaw under that K (`fulcrum simulate --csv`), written out as a rig's logger would (its own
// column names, time in s, the cart in cm, the tilt in degrees) with a known error added to each
// output: d_x(t) = a_x sin(2 pi 0.7 t) on the cart and d_theta(t) = a_theta sin(2 pi 1.1 t) on
// the tilt, amplitudes chosen so that mean(d^2) is the seed's own MSE (0.0113 and 0.0139). The
// model run in the loop reproduces the simulated run to E < 1e-5 (checked without the errors),
// so the reported MSE must be mean(d^2) to within the Cauchy-Schwarz bound 2 sqrt(mean(d^2) E) + E.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <string>
#include <unistd.h>
#include <vector>

#include "support/run_cli.hpp"
#include "support/seed_values.hpp"

using fulcrum::test::run_cli;
using fulcrum::test::run_cli_spec;
using fulcrum::test::seed_values;
using nlohmann::json;
using Catch::Matchers::Contains;

namespace {

constexpr double kPiCli = 3.14159265358979323846;
const json kSeed000K = {{72.5807, -44.0340, 4.2323, -13.9846}};

std::string tmp(const std::string& tag) { return "/tmp/fulcrum-cli-identify-" + std::to_string(::getpid()) + "-" + tag; }

struct Table {
    std::vector<std::string> names;
    std::vector<std::vector<double>> rows;
    std::size_t col(const std::string& n) const {
        for (std::size_t i = 0; i < names.size(); ++i)
            if (names[i] == n) return i;
        throw std::runtime_error("no column " + n);
    }
};

Table read_table(const std::string& path) {
    std::ifstream in(path);
    Table t;
    std::string line, cell;
    std::getline(in, line);
    std::stringstream h(line);
    while (std::getline(h, cell, ',')) t.names.push_back(cell);
    while (std::getline(in, line)) {
        std::stringstream s(line);
        std::vector<double> row;
        while (std::getline(s, cell, ',')) row.push_back(std::stod(cell));
        t.rows.push_back(row);
    }
    return t;
}

// The seesaw under seed 000's K from the seed's initial state, 10 s at 1 ms, as a CSV.
std::string simulated_run() {
    const std::string csv = tmp("sim.csv");
    const json spec = {{"plant", "seesaw"}, {"duration_s", 10}, {"dt_s", 0.001},
                       {"x0", seed_values()["seesaw"]["initial_state"]},
                       {"controller", {{"K", kSeed000K}}}, {"actuator", {{"saturation_v", 6}}}};
    const std::string spec_path = tmp("sim.json");
    std::ofstream(spec_path) << spec.dump();
    const auto r = run_cli("simulate " + spec_path + " --csv " + csv);
    std::remove(spec_path.c_str());
    REQUIRE(r.exit_code == 0);
    return csv;
}

double d_x(double t, double a) { return a * std::sin(2 * kPiCli * 0.7 * t); }
double d_theta(double t, double a) { return a * std::sin(2 * kPiCli * 1.1 * t); }

struct Measured {
    std::string path;
    double mean_dx2 = 0, mean_dtheta2 = 0;  // the added errors' mean squares, SI units
};

// The logger's file: time_s, cart_cm, tilt_deg (no input column: the loop is the model's own).
Measured write_measured(const Table& sim, double a_x, double a_theta, const std::string& tag) {
    Measured m;
    m.path = tmp(tag + ".csv");
    std::ofstream out(m.path);
    out << std::setprecision(17) << "time_s,cart_cm,tilt_deg\n";
    const std::size_t t = sim.col("t_s"), x = sim.col("x_c_meas_m"), th = sim.col("theta_meas_rad");
    for (const auto& row : sim.rows) {
        const double dx = d_x(row[t], a_x), dth = d_theta(row[t], a_theta);
        m.mean_dx2 += dx * dx;
        m.mean_dtheta2 += dth * dth;
        out << row[t] << "," << (row[x] + dx) * 100.0 << "," << (row[th] + dth) * 180.0 / kPiCli << "\n";
    }
    m.mean_dx2 /= static_cast<double>(sim.rows.size());
    m.mean_dtheta2 /= static_cast<double>(sim.rows.size());
    return m;
}

json validation_spec(const std::string& csv) {
    return {{"plant", "seesaw"},
            {"data", {{{"csv", csv}}}},
            {"columns", {{"t", "time_s"}, {"outputs", {{"x_c", "cart_cm"}, {"theta", "tilt_deg"}}}}},
            {"units", {{"cart_cm", "cm"}, {"tilt_deg", "deg"}}},
            {"loop", "closed"},
            {"controller", {{"K", kSeed000K}, {"u_limit_v", 6}}},
            {"x0", seed_values()["seesaw"]["initial_state"]},
            {"estimate", json::object()}};
}

}  // namespace

TEST_CASE("fulcrum identify: seed 000's closed-loop model validation on an imported CSV reports the MSE of both outputs",
          "[cli][identify]") {
    const std::string sim_csv = simulated_run();
    const Table sim = read_table(sim_csv);
    REQUIRE(sim.rows.size() == 10001);

    // Without the added errors: the model in its own loop reproduces the run.
    const Measured clean = write_measured(sim, 0.0, 0.0, "clean");
    const auto base = run_cli_spec("identify", validation_spec(clean.path));
    INFO(base.out);
    REQUIRE(base.exit_code == 0);
    const double E = 1e-5;
    const json& bo = base.json["fit"]["estimation"][0]["outputs"];
    CHECK(bo["x_c"]["mse"].get<double>() < E);
    CHECK(bo["theta"]["mse"].get<double>() < E);
    CHECK(base.json["parameters"].empty());
    CHECK(base.json["loop"] == "closed");

    // With them: the seed's own MSE values come back.
    const Measured m = write_measured(sim, std::sqrt(2 * 0.0113), std::sqrt(2 * 0.0139), "seed000");
    const auto r = run_cli_spec("identify", validation_spec(m.path));
    INFO(r.out);
    REQUIRE(r.exit_code == 0);
    const json& o = r.json["fit"]["estimation"][0]["outputs"];
    const double mx = o["x_c"]["mse"].get<double>(), mt = o["theta"]["mse"].get<double>();
    CHECK(std::abs(mx - m.mean_dx2) <= 2 * std::sqrt(m.mean_dx2 * E) + E);
    CHECK(std::abs(mt - m.mean_dtheta2) <= 2 * std::sqrt(m.mean_dtheta2 * E) + E);
    CHECK(mx == Approx(0.0113).epsilon(0.05));
    CHECK(mt == Approx(0.0139).epsilon(0.05));
    CHECK(o["x_c"]["unit"] == "m");
    CHECK(o["theta"]["unit"] == "rad");
    // FitPercent with MATLAB's normalization is reported beside it, and says so.
    CHECK(o["x_c"]["fit_percent"].is_number());
    CHECK_THAT(r.json["fit"]["normalization"].get<std::string>(), Contains("MATLAB"));

    // A relative path is the spec file's neighbour.
    json rel = validation_spec(m.path.substr(m.path.find_last_of('/') + 1));
    const std::string rel_spec = tmp("relative.json");
    std::ofstream(rel_spec) << rel.dump();
    const auto rr = run_cli("identify " + rel_spec);
    INFO(rr.out);
    CHECK(rr.exit_code == 0);
    CHECK(rr.json["fit"]["estimation"][0]["outputs"]["x_c"]["mse"].get<double>() == Approx(mx));
    for (const auto& p : {sim_csv, clean.path, m.path, rel_spec}) std::remove(p.c_str());
}

TEST_CASE("fulcrum identify errors: exit 2 with the field, the line and the column", "[cli][identify][errors]") {
    const std::string csv = tmp("bad.csv");
    std::ofstream(csv) << "time_s,cart_cm,tilt_deg\n0,1,2\n0.001,1,2\n0.002,oops,2\n";
    auto r = run_cli_spec("identify", validation_spec(csv));
    INFO(r.out);
    CHECK(r.exit_code == 2);
    CHECK(r.json["field"] == "data[0].csv");
    CHECK_THAT(r.json.value("error", ""), Contains("line 4") && Contains("cart_cm"));

    std::ofstream(csv) << "time_s,cart_cm\n0,1\n0.001,1\n";
    r = run_cli_spec("identify", validation_spec(csv));
    CHECK(r.exit_code == 2);
    CHECK(r.json["field"] == "columns.outputs.theta");
    CHECK_THAT(r.json.value("error", ""), Contains("no column \"tilt_deg\"; its columns: time_s, cart_cm"));

    // The seesaw has no sensitivity model: a fit is refused by name, a validation is not.
    std::ofstream(csv) << "time_s,cart_cm,tilt_deg\n0,1,2\n0.001,1,2\n0.002,1,2\n";
    json spec = validation_spec(csv);
    spec["estimate"] = {{"B_c", {{"initial", 5}}}};
    r = run_cli_spec("identify", spec);
    CHECK(r.exit_code == 2);
    CHECK(r.json["field"] == "plant");

    r = run_cli("identify");
    CHECK(r.exit_code == 2);
    r = run_cli("identify /nonexistent/spec.json");
    CHECK(r.exit_code == 2);
    CHECK(r.json["field"] == "SPEC");
    std::remove(csv.c_str());
}

TEST_CASE("fulcrum simulate with a PRBS input (open loop, K = 0) then fulcrum identify: the QUBE's b_r, b_p, k_m within 2 %",
          "[cli][identify][excitation]") {
    // The simulator's own QUBE (encoders quantized, its default parameters: b_r 0.0027,
    // b_p 4.3e-5, k_m = k_t 0.042, seed 003 Table 4.6), hanging, driven by a 1 V PRBS in the
    // band 0.2-5 Hz for 10 s; the guesses 2x, 0.5x, 2x off.
    const std::string csv = tmp("prbs.csv");
    const json run = {{"plant", "qube"}, {"duration_s", 10}, {"dt_s", 0.002}, {"x0", {0, kPiCli, 0, 0}},
                      {"controller", {{"K", {{0, 0, 0, 0}}},
                                      {"excitation", {{"shape", "prbs"}, {"amplitude", 1.0}, {"band_hz", {0.2, 5}}}}}}};
    const std::string run_path = tmp("prbs-run.json");
    std::ofstream(run_path) << run.dump();
    const auto sim = run_cli("simulate " + run_path + " --csv " + csv);
    INFO(sim.out);
    REQUIRE(sim.exit_code == 0);
    // The design says what the PRBS is: clock 0.443 / 5 Hz, the shortest register spanning 5 s.
    CHECK(sim.json["design"]["excitation"]["clock_s"].get<double>() == Approx(0.0886));
    CHECK(sim.json["design"]["excitation"]["order"] == 6);
    // The recorded input is the PRBS: +/- 1 V only.
    const Table t = read_table(csv);
    const std::size_t u = t.col("u_V");
    for (const auto& row : t.rows) CHECK(std::abs(std::abs(row[u]) - 1.0) < 1e-12);

    const json spec = {{"plant", "qube"},
                       {"data", {{{"csv", csv}}}},
                       {"loop", "open"},
                       {"estimate", {{"b_r", {{"initial", 0.0054}, {"min", 1e-5}, {"max", 0.1}}},
                                     {"b_p", {{"initial", 2.15e-5}}},
                                     {"k_m", {{"initial", 0.084}, {"tied", {"k_t"}}}}}}};
    const auto r = run_cli_spec("identify", spec);
    INFO(r.out);
    REQUIRE(r.exit_code == 0);
    CHECK(std::abs(r.json["parameters"]["b_r"]["value"].get<double>() / 0.0027 - 1) < 0.02);
    CHECK(std::abs(r.json["parameters"]["b_p"]["value"].get<double>() / 4.3e-5 - 1) < 0.02);
    CHECK(std::abs(r.json["parameters"]["k_m"]["value"].get<double>() / 0.042 - 1) < 0.02);
    for (const auto& p : {csv, run_path}) std::remove(p.c_str());
}

TEST_CASE("the shipped examples: examples/qube_prbs_run.json's CSV beside examples/qube_identify.json identifies the QUBE",
          "[cli][identify][examples]") {
    // The README's two commands, in a scratch folder: the CSV next to a copy of the spec, as
    // the spec's relative "csv" expects.
    const std::string examples = std::string(FULCRUM_TEST_DATA_DIR) + "/../../examples";
    const std::string dir = tmp("examples");
    REQUIRE(std::system(("mkdir -p " + dir + " && cp " + examples + "/qube_identify.json " + dir + "/").c_str()) == 0);
    const auto sim = run_cli("simulate " + examples + "/qube_prbs_run.json --csv " + dir + "/qube_prbs.csv");
    INFO(sim.out);
    REQUIRE(sim.exit_code == 0);
    const auto r = run_cli("identify " + dir + "/qube_identify.json");
    INFO(r.out);
    REQUIRE(r.exit_code == 0);
    CHECK(std::abs(r.json["parameters"]["b_r"]["value"].get<double>() / 0.0027 - 1) < 0.02);
    CHECK(std::abs(r.json["parameters"]["k_m"]["value"].get<double>() / 0.042 - 1) < 0.02);
    CHECK(r.json["fit"]["estimation"][0]["data"] == "PRBS 0.2-5 Hz");
    REQUIRE(std::system(("rm -rf " + dir).c_str()) == 0);
}
