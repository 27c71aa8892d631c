// requests/identify_request.hpp: the identify spec read from CSV files with a column mapping
// and units, the fit reported, and every bad input refused naming its field.
// The data are synthetic QUBE runs with known parameters (tests/support/synthetic_qube.hpp),
// written to CSV in other units than SI (time in ms, the arm in degrees) so that the mapping
// and the conversion are what is tested.
#include "requests/identify_request.hpp"

#include <atomic>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <unistd.h>

#include "core/plants/qube.hpp"
#include "support/synthetic_qube.hpp"

using fulcrum::requests::RequestError;
using nlohmann::json;

namespace {

constexpr double kPiHere = 3.14159265358979323846;

std::string temp_path(const std::string& tag) {
    return "/tmp/fulcrum-identify-request-" + std::to_string(::getpid()) + "-" + tag + ".csv";
}

// Writes e as CSV: time_ms, arm_deg, pend_rad, volts.
std::string write_csv(const fulcrum::core::Experiment& e, const std::string& tag) {
    const std::string path = temp_path(tag);
    std::ofstream out(path);
    out << std::setprecision(17) << "time_ms,arm_deg,pend_rad,volts\n";
    for (Eigen::Index k = 0; k < e.t.size(); ++k)
        out << e.t(k) * 1e3 << "," << e.y(k, 0) * 180.0 / kPiHere << "," << e.y(k, 1) << "," << e.u(k) << "\n";
    return path;
}

json base_spec(const std::string& csv) {
    return {{"plant", "qube"},
            {"data", {{{"csv", csv}, {"name", "sweep"}}}},
            {"columns",
             {{"t", "time_ms"}, {"outputs", {{"arm", "arm_deg"}, {"pendulum", "pend_rad"}}}, {"input", "volts"}}},
            {"units", {{"time_ms", "ms"}, {"arm_deg", "deg"}}},
            {"loop", "open"}};
}

void expect_field(const json& spec, const std::string& field, const std::string& words, bool at_fit = false) {
    try {
        auto p = fulcrum::requests::prepare_identification(spec);
        if (at_fit) fulcrum::requests::identify(p);
        FAIL("no error for " << spec.dump());
    } catch (const RequestError& e) {
        INFO(e.what());
        CHECK(e.field() == field);
        CHECK_THAT(e.what(), Catch::Contains(words));
    }
}

struct Files {
    std::vector<std::string> paths;
    ~Files() {
        for (const auto& p : paths) std::remove(p.c_str());
    }
};

}  // namespace

TEST_CASE(
    "identify request: b_r, b_p, k_m (k_t tied) from CSV in ms and degrees, within 2 % of the truth, "
    "a validation run and the report's fields",
    "[identify]") {
    const fulcrum::core::Qube truth;
    Files files;
    fulcrum::test::SyntheticQube o;
    o.duration_s = 8.0;
    const std::string est = write_csv(fulcrum::test::synthetic_qube(truth, o), "est");
    o.duration_s = 6.0;
    const std::string val = write_csv(fulcrum::test::synthetic_qube(truth, o), "val");
    files.paths = {est, val};

    json spec = base_spec(est);
    spec["validation"] = {{{"csv", val}}};
    const auto& p = truth.params();
    spec["estimate"] = {{"b_r", {{"initial", 2.5 * p.b_r}, {"min", 1e-5}, {"max", 0.1}}},
                        {"b_p", {{"initial", 0.4 * p.b_p}}},
                        {"k_m", {{"initial", 2.0 * p.k_m}, {"tied", {"k_t"}}}}};
    auto prepared = fulcrum::requests::prepare_identification(spec);
    int calls = 0;
    const json r = fulcrum::requests::identify(prepared, [&](const fulcrum::core::GreyBoxIteration&) {
        ++calls;
        return true;
    });
    INFO(r.dump(1));
    CHECK(r["identifiable"] == true);
    CHECK(r["converged"] == true);
    CHECK(calls >= 1);
    const double truths[] = {p.b_r, p.b_p, p.k_m};
    const char* names[] = {"b_r", "b_p", "k_m"};
    for (int i = 0; i < 3; ++i) {
        const json& q = r["parameters"][names[i]];
        INFO(names[i]);
        CHECK(std::abs(q["value"].get<double>() / truths[i] - 1.0) < 0.02);
        CHECK(q["std_error"].is_number());
        CHECK(q["at_bound"].is_null());
        CHECK(q["log"] == true);
    }
    CHECK(r["parameters"]["k_m"]["tied"] == json{"k_t"});
    // The estimated k_m is in the parameter set that comes back, and so is k_t tied to it.
    CHECK(r["params"]["k_t"].get<double>() == r["parameters"]["k_m"]["value"].get<double>());
    // Correlation: symmetric, unit diagonal, in [-1, 1].
    const json& c = r["correlation"]["matrix"];
    REQUIRE(c.size() == 3);
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
            CHECK(std::abs(c[i][j].get<double>()) <= 1.0 + 1e-12);
            CHECK(c[i][j].get<double>() == Approx(c[j][i].get<double>()));
            if (i == j) CHECK(c[i][j].get<double>() == Approx(1.0));
        }
    // The cost falls from the guesses to the estimate, one entry per iteration and the start.
    const auto cost = r["cost"].get<std::vector<double>>();
    REQUIRE(cost.size() >= 2);
    CHECK(cost.back() < 1e-3 * cost.front());
    // The fits: both outputs, both runs; the quantization alone leaves more than 99 % on the
    // estimation data and on the validation run.
    for (const char* out : {"arm", "pendulum"}) {
        INFO(out);
        CHECK(r["fit"]["estimation"][0]["outputs"][out]["fit_percent"].get<double>() > 99.0);
        CHECK(r["fit"]["validation"][0]["outputs"][out]["fit_percent"].get<double>() > 95.0);
        CHECK(r["fit"]["estimation"][0]["outputs"][out]["unit"] == "rad");
    }
    CHECK(r["fit"]["estimation"][0]["data"] == "sweep");
    // The validation run's start was fitted to its own outputs (the default), and reported.
    REQUIRE(r["validation_x0"].size() == 1);
    CHECK(r["validation_x0"][0].size() == 4);
    // The estimate predicts the validation run as well as the truth does: the truth's own
    // validation (nothing estimated, the same start state read from the data) is the reference.
    json truth_spec = base_spec(val);
    auto truth_prepared = fulcrum::requests::prepare_identification(truth_spec);
    const json t = fulcrum::requests::identify(truth_prepared);
    CHECK(t["parameters"].empty());
    for (const char* out : {"arm", "pendulum"}) {
        INFO(out);
        const double mse = r["fit"]["validation"][0]["outputs"][out]["mse"].get<double>();
        const double reference = t["fit"]["estimation"][0]["outputs"][out]["mse"].get<double>();
        CHECK(mse < 1.1 * reference);
        CHECK(mse > 0.9 * reference);
    }
}

TEST_CASE("identify request: b_r and k_m together, untied, cannot be identified: field estimate, the trade-off named",
          "[identify]") {
    const fulcrum::core::Qube truth;
    Files files;
    fulcrum::test::SyntheticQube o;
    o.duration_s = 4.0;
    const std::string est = write_csv(fulcrum::test::synthetic_qube(truth, o), "unid");
    files.paths = {est};
    json spec = base_spec(est);
    spec["estimate"] = {{"b_r", {{"initial", 2 * truth.params().b_r}}}, {"k_m", {{"initial", 2 * truth.params().k_m}}}};
    try {
        auto p = fulcrum::requests::prepare_identification(spec);
        fulcrum::requests::identify(p);
        FAIL("an unidentifiable set was reported as an estimate");
    } catch (const RequestError& e) {
        INFO(e.what());
        CHECK(e.field() == "estimate");
        CHECK(e.kind() == "not_identifiable");
        CHECK_THAT(e.what(), Catch::Contains("b_r") && Catch::Contains("k_m") && Catch::Contains("trade off"));
    }
}

TEST_CASE("identify request: bad inputs name the field", "[identify][errors]") {
    const fulcrum::core::Qube truth;
    Files files;
    fulcrum::test::SyntheticQube o;
    o.duration_s = 1.0;
    const fulcrum::core::Experiment e = fulcrum::test::synthetic_qube(truth, o);
    const std::string good = write_csv(e, "good");
    files.paths.push_back(good);
    const json b_r = {{"b_r", {{"initial", 0.003}}}};

    SECTION("a missing column: the mapping's field, the file's own columns listed") {
        json s = base_spec(good);
        s["columns"]["outputs"]["arm"] = "arm";
        s["estimate"] = b_r;
        expect_field(s, "columns.outputs.arm", "has no column \"arm\"; its columns: time_ms, arm_deg, pend_rad, volts");
        s = base_spec(good);
        s["columns"]["input"] = "u";
        expect_field(s, "columns.input", "no column \"u\"");
    }
    SECTION("time that goes back: the data row and the line") {
        const std::string path = temp_path("backwards");
        files.paths.push_back(path);
        std::ofstream(path) << "time_ms,arm_deg,pend_rad,volts\n0,0,3.14,0\n2,0,3.14,0\n1,0,3.14,0\n3,0,3.14,0\n";
        expect_field(base_spec(path), "columns.t", "not increasing at data row 3 (line 4: 1 after 2)");
    }
    SECTION("a NaN or a word in a cell: the file, the line and the column") {
        const std::string path = temp_path("nan");
        files.paths.push_back(path);
        std::ofstream(path) << "time_ms,arm_deg,pend_rad,volts\n0,0,3.14,0\n2,NaN,3.14,0\n";
        try {
            fulcrum::requests::prepare_identification(base_spec(path));
            FAIL("NaN accepted");
        } catch (const RequestError& err) {
            INFO(err.what());
            CHECK(err.field() == "data[0].csv");
            CHECK_THAT(err.what(), Catch::Contains("line 3") && Catch::Contains("arm_deg") && Catch::Contains(path));
        }
    }
    SECTION("a file that is not there: data[0].csv's path in the message") {
        expect_field(base_spec("/nonexistent/run.csv"), "data[0].csv", "/nonexistent/run.csv");
    }
    SECTION("bounds that exclude the guess, bounds the wrong way round, an unknown parameter, a tie to itself") {
        json s = base_spec(good);
        s["estimate"] = {{"b_r", {{"initial", 0.5}, {"min", 1e-5}, {"max", 0.1}}}};
        expect_field(s, "estimate.b_r.initial", "outside", true);
        s["estimate"] = {{"b_r", {{"initial", 0.05}, {"min", 0.1}, {"max", 0.01}}}};
        expect_field(s, "estimate.b_r", "bounds", true);
        s["estimate"] = {{"b_x", {{"initial", 0.05}}}};
        expect_field(s, "estimate.b_x", "unknown qube parameter \"b_x\"", true);
        s["estimate"] = {{"b_r", {{"initial", 0.05}, {"tied", {"b_r"}}}}};
        expect_field(s, "estimate.b_r.tied", "tied to itself", true);
        s["estimate"] = {{"b_r", {{"min", 0.05}}}};
        expect_field(s, "estimate.b_r.initial", "needs an initial guess");
    }
    SECTION("the loop and the controller") {
        json s = base_spec(good);
        s["loop"] = "closed";
        expect_field(s, "controller.K", "needs the gain the data were recorded with");
        s["controller"] = {{"K", {{1, 2, 3}}}};
        expect_field(s, "controller.K", "must be 1 x 4, got 1 x 3");
        s["loop"] = "sideways";
        expect_field(s, "loop", "\"open\"");
        s = base_spec(good);
        s["controller"] = {{"K", {{1, 2, 3, 4}}}};
        expect_field(s, "controller.K", "is for \"loop\": \"closed\"");
    }
    SECTION("units, states, x0, options") {
        json s = base_spec(good);
        s["units"]["arm_deg"] = "furlong";
        expect_field(s, "units.arm_deg", "must be one of deg, rad, rev");
        s = base_spec(good);
        s["columns"]["outputs"] = {{"elbow", "arm_deg"}};
        expect_field(s, "columns.outputs.elbow",
                     "not a state of qube; its states: arm, pendulum, arm_dot, pendulum_dot");
        s = base_spec(good);
        s["x0"] = {0, 0};
        expect_field(s, "x0", "x0 has 2 entries, qube has 4 states");
        s["x0"] = "sideways";
        expect_field(s, "x0", "\"estimate\", \"first_sample\" or a state vector");
        s = base_spec(good);
        s["options"] = {{"validation_x0", "given"}};
        expect_field(s, "options.validation_x0", "\"estimate\" or \"first_sample\"");
        s = base_spec(good);
        s["options"] = {{"max_iterations", 0}};
        expect_field(s, "options.max_iterations", "");
        s = base_spec(good);
        s["options"] = {{"segment_s", 0.001}};
        s["estimate"] = b_r;
        expect_field(s, "options.segment_s", "shorter than 2 samples", true);
        s = base_spec(good);
        s["frobnicate"] = 1;
        expect_field(s, "frobnicate", "");
        s = base_spec(good);
        s.erase("data");
        expect_field(s, "data", "give a list of runs");
    }
}

TEST_CASE(
    "identify request: a gap in t needing more than max_substeps_per_sample RK4 substeps a sample is refused naming "
    "the entry, the rows and the limit, and a cancel flag stops the work within a substep",
    "[identify][issue19]") {
    Files files;
    const std::string path = temp_path("gap");
    files.paths = {path};
    {
        std::ofstream out(path);
        out << "time_ms,arm_deg,pend_rad,volts\n0,0,3.14159,0\n1e8,0,3.14159,0\n2e8,0,3.14159,0\n";
    }
    json spec = base_spec(path);
    spec["estimate"] = json::object();
    expect_field(spec, "data[0]", "max_substeps_per_sample");
    spec["estimate"] = {{"b_r", {{"initial", 0.005}}}};
    expect_field(spec, "data[0]", "between rows 0 and 1");
    // The limit as given: at 1e9 the same data are accepted, and a set cancel flag ends the
    // fit at its first substep (the estimate so far, no fits) instead of 1e8 substeps a sample.
    auto p = fulcrum::requests::prepare_identification(spec, fulcrum::requests::csv_file_source, 1'000'000'000);
    std::atomic<bool> cancel{true};
    p.options.simulation.cancel = &cancel;
    const json r = fulcrum::requests::identify(p);
    CHECK(r.at("cancelled") == true);
    CHECK(r.at("parameters").at("b_r").at("value").get<double>() == Approx(0.005));
    CHECK_FALSE(r.contains("fit"));
}

TEST_CASE("identify request: a CSV's held column marks the rows the fit leaves out, and a value not 0 or 1 is refused",
          "[identify][held]") {
    const fulcrum::core::Qube truth;
    fulcrum::test::SyntheticQube s;
    s.duration_s = 0.5;
    const fulcrum::core::Experiment e = synthetic_qube(truth, s);
    const auto write = [&](const std::string& tag, const std::string& bad) {
        const std::string path = temp_path(tag);
        std::ofstream out(path);
        out << std::setprecision(17) << "time_ms,arm_deg,pend_rad,volts,held\n";
        for (Eigen::Index k = 0; k < e.t.size(); ++k)
            out << e.t(k) * 1e3 << "," << e.y(k, 0) * 180.0 / kPiHere << "," << e.y(k, 1) << "," << e.u(k) << ","
                << (k == 7 && !bad.empty() ? bad
                    : k % 10 == 3          ? "1"
                                           : "0")
                << "\n";
        return path;
    };
    const std::string good = write("held", "");
    auto p = fulcrum::requests::prepare_identification(base_spec(good));
    REQUIRE(p.data.size() == 1);
    const auto& held = p.data[0].held;
    REQUIRE(held.size() == static_cast<std::size_t>(e.t.size()));
    long marked = 0;
    for (std::size_t k = 0; k < held.size(); ++k) {
        CHECK(held[k] == (k % 10 == 3));
        marked += held[k] ? 1 : 0;
    }
    CHECK(marked == 25);  // rows 3, 13, ..., 243 of 251
    const json report = fulcrum::requests::identify(p);
    CHECK(report["fit"]["estimation"][0]["held_rows"] == 25);
    std::remove(good.c_str());
    // A file without the column: every row measured, as before.
    const std::string plain = write_csv(e, "plain");
    CHECK(fulcrum::requests::prepare_identification(base_spec(plain)).data[0].held.empty());
    std::remove(plain.c_str());
    for (const std::string bad : {"2", "0.5", "-1"}) {
        const std::string path = write("held-bad", bad);
        expect_field(base_spec(path), "csv", "data row 8, column \"held\": '" + bad + "' is not 0 or 1");
        std::remove(path.c_str());
    }
}
