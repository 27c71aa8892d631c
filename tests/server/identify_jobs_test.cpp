// server/run_import and server/identify_jobs end to end: a measured run imported from CSV,
// stored and exported like any run, then identified from the store over the real API, the
// cost streamed over a real WebSocket, cancelled, refused when busy; the store's rows checked.
// The data are synthetic QUBE runs with known parameters (tests/support/synthetic_qube.hpp).
#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <iomanip>
#include <sstream>
#include <thread>

#include "core/plants/qube.hpp"
#include "server/lab.hpp"
#include "server/server.hpp"
#include "support/http_client.hpp"
#include "support/synthetic_qube.hpp"

namespace {

struct IdentifyLab {
    explicit IdentifyLab(std::int64_t max_identify_samples = 400'000) {
        base = fulcrum::test::fs::temp_directory_path() / ("fulcrum-identify-lab-" + std::to_string(::getpid()));
        fulcrum::test::fs::remove_all(base);
        fulcrum::test::fs::create_directories(base);
        fulcrum::server::Config c;
        c.host = "127.0.0.1";
        c.port = 0;
        c.max_identify_samples = max_identify_samples;
        server = std::make_unique<fulcrum::server::Server>(c);
        lab = std::make_unique<fulcrum::server::Lab>(*server, (base / "fulcrum.db").string());
        server->start();
        port = server->port();
    }
    ~IdentifyLab() {
        lab->stop_all();
        server->stop();
        lab.reset();
        server.reset();
        std::error_code ec;
        fulcrum::test::fs::remove_all(base, ec);
    }
    fulcrum::test::Reply post(const std::string& target, const nlohmann::json& body) {
        return fulcrum::test::call(port, fulcrum::test::http::verb::post, target, body.dump());
    }
    nlohmann::json get_json(const std::string& target) { return fulcrum::test::get(port, target).json_body(); }
    nlohmann::json wait_identification(std::int64_t id, double timeout_s = 120) {
        const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
        for (;;) {
            nlohmann::json j = get_json("/api/identify/" + std::to_string(id));
            if (j.at("status") != "running" || std::chrono::steady_clock::now() > until) return j;
            std::this_thread::sleep_for(std::chrono::milliseconds(20));
        }
    }
    fulcrum::test::fs::path base;
    std::unique_ptr<fulcrum::server::Server> server;
    std::unique_ptr<fulcrum::server::Lab> lab;
    unsigned short port = 0;
};

constexpr double kImportDeg = 3.14159265358979323846 / 180.0;

// The experiment as a logger would write it: time in ms, the arm in degrees.
std::string csv_text(const fulcrum::core::Experiment& e) {
    std::ostringstream out;
    out << std::setprecision(17) << "time_ms,arm_deg,pend_rad,volts\n";
    for (Eigen::Index k = 0; k < e.t.size(); ++k) out << e.t(k) * 1e3 << "," << e.y(k, 0) / kImportDeg << "," << e.y(k, 1) << "," << e.u(k) << "\n";
    return out.str();
}

nlohmann::json import_body(const std::string& csv) {
    return {{"plant", "qube"},
            {"name", "sweep"},
            {"file", "sweep.csv"},
            {"csv", csv},
            {"columns", {{"t", "time_ms"}, {"outputs", {{"arm", "arm_deg"}, {"pendulum", "pend_rad"}}}, {"input", "volts"}}},
            {"units", {{"time_ms", "ms"}, {"arm_deg", "deg"}}}};
}

nlohmann::json three_parameters(const fulcrum::core::QubeParams& p) {
    return {{"b_r", {{"initial", 2.5 * p.b_r}, {"min", 1e-5}, {"max", 0.1}}},
            {"b_p", {{"initial", 0.4 * p.b_p}}},
            {"k_m", {{"initial", 2.0 * p.k_m}, {"tied", {"k_t"}}}}};
}

}  // namespace

TEST_CASE("import: a CSV in ms and degrees becomes a stored run (source imported) that lists, exports and replays in SI",
          "[server][identify]") {
    IdentifyLab f;
    const fulcrum::core::Qube truth;
    fulcrum::test::SyntheticQube o;
    o.duration_s = 2.0;
    const fulcrum::core::Experiment e = fulcrum::test::synthetic_qube(truth, o);
    const auto r = f.post("/api/runs/import", import_body(csv_text(e)));
    INFO(r.body);
    REQUIRE(r.status == 201);
    const std::int64_t id = r.json_body().at("id");
    CHECK(r.json_body().at("samples") == e.t.size());
    const nlohmann::json run = f.get_json("/api/runs/" + std::to_string(id));
    CHECK(run.at("source") == "imported");
    CHECK(run.at("status") == "completed");
    CHECK(run.at("plant") == "qube");
    CHECK(run.at("name") == "sweep");
    CHECK(run.at("samples") == e.t.size());
    CHECK(run.at("spec").at("file") == "sweep.csv");
    CHECK_FALSE(run.at("spec").contains("csv"));  // the file's text is in the samples, not twice
    // The export: the store's own CSV, in SI (s, rad), the true states unknown.
    const auto csv = fulcrum::test::get(f.port, "/api/runs/" + std::to_string(id) + "/samples.csv");
    REQUIRE(csv.status == 200);
    std::istringstream in(csv.body);
    std::string header, line;
    std::getline(in, header);
    CHECK(header.find("arm_meas_rad") != std::string::npos);  // the unit in the header
    std::vector<std::string> names;
    {
        std::istringstream h(header);
        std::string c;
        while (std::getline(h, c, ',')) names.push_back(c);
    }
    const auto col = [&](const std::string& n) { return std::find(names.begin(), names.end(), n) - names.begin(); };
    Eigen::Index k = 0;
    double worst = 0;
    while (std::getline(in, line)) {
        std::vector<std::string> cells;
        std::istringstream s(line);
        std::string c;
        while (std::getline(s, c, ',')) cells.push_back(c);
        REQUIRE(k < e.t.size());
        CHECK(std::stod(cells[static_cast<std::size_t>(col("t_s"))]) == Approx(e.t(k)).margin(1e-6));
        worst = std::max(worst, std::abs(std::stod(cells[static_cast<std::size_t>(col("arm_meas_rad"))]) - e.y(k, 0)));
        CHECK(std::stod(cells[static_cast<std::size_t>(col("u_V"))]) == Approx(e.u(k)).epsilon(1e-12));
        CHECK(cells[static_cast<std::size_t>(col("arm_rad"))] == "nan");
        ++k;
    }
    CHECK(k == e.t.size());
    CHECK(worst < 1e-12);  // degrees to radians and back through the store
    // The runs list says where each run came from.
    const nlohmann::json list = f.get_json("/api/runs");
    CHECK(list.at("runs").at(0).at("source") == "imported");
}

TEST_CASE("import errors: 400 naming the field, the line and the column, nothing stored", "[server][identify][errors]") {
    IdentifyLab f;
    nlohmann::json body = import_body("time_ms,arm_deg,pend_rad,volts\n0,1,3.1,0\n2,zwei,3.1,0\n");
    auto r = f.post("/api/runs/import", body);
    CHECK(r.status == 400);
    CHECK(r.json_body().at("field") == "csv");
    CHECK_THAT(r.json_body().at("error").get<std::string>(), Catch::Contains("line 3") && Catch::Contains("arm_deg"));
    body = import_body("time_ms,arm_deg,pend_rad,volts\n0,1,3.1,0\n");
    body["columns"]["outputs"]["arm_dot"] = "volts";
    r = f.post("/api/runs/import", body);
    CHECK(r.status == 400);
    CHECK(r.json_body().at("field") == "columns.outputs.arm_dot");
    CHECK_THAT(r.json_body().at("error").get<std::string>(), Catch::Contains("not a measured channel"));
    body = import_body("time_ms,arm,pend_rad,volts\n0,1,3.1,0\n");
    r = f.post("/api/runs/import", body);
    CHECK(r.status == 400);
    CHECK(r.json_body().at("field") == "columns.outputs.arm");
    body = import_body("time_ms,arm_deg,pend_rad,volts\n0,1,3.1,0\n");
    body["plant"] = "tricycle";
    r = f.post("/api/runs/import", body);
    CHECK(r.status == 400);
    CHECK(r.json_body().at("field") == "plant");
    CHECK(f.get_json("/api/runs").at("total") == 0);
}

TEST_CASE("identify over the API: from a stored run, the cost streamed over the WebSocket, the result stored with the run",
          "[server][identify]") {
    IdentifyLab f;
    const fulcrum::core::Qube truth;
    fulcrum::test::SyntheticQube o;
    o.duration_s = 6.0;
    const auto imported = f.post("/api/runs/import", import_body(csv_text(fulcrum::test::synthetic_qube(truth, o))));
    REQUIRE(imported.status == 201);
    const std::int64_t run = imported.json_body().at("id");

    const nlohmann::json spec = {{"plant", "qube"}, {"name", "dampings"}, {"data", {{{"run_id", run}}}},
                                 {"estimate", three_parameters(truth.params())}};
    const auto started = f.post("/api/identify", spec);
    INFO(started.body);
    REQUIRE(started.status == 202);
    const std::int64_t id = started.json_body().at("id");
    fulcrum::test::WsClient ws;
    ws.connect(f.port, "/ws/identify/" + std::to_string(id));
    std::vector<double> costs;
    nlohmann::json done;
    for (int i = 0; i < 1000; ++i) {
        const nlohmann::json m = nlohmann::json::parse(ws.read());
        if (m.at("type") == "iteration") {
            CHECK(m.at("iteration") == static_cast<int>(costs.size()));  // each once, in order (replayed, then live)
            costs.push_back(m.at("cost"));
        } else {
            done = m;
            break;
        }
    }
    REQUIRE(done.at("type") == "done");
    CHECK(done.at("status") == "completed");
    REQUIRE(costs.size() >= 2);
    CHECK(costs.back() < costs.front());
    const nlohmann::json j = f.wait_identification(id);
    CHECK(j.at("status") == "completed");
    CHECK(j.at("runs").at("estimation") == nlohmann::json{run});
    const nlohmann::json& params = j.at("result").at("parameters");
    CHECK(std::abs(params.at("b_r").at("value").get<double>() / truth.params().b_r - 1) < 0.02);
    CHECK(std::abs(params.at("b_p").at("value").get<double>() / truth.params().b_p - 1) < 0.02);
    CHECK(std::abs(params.at("k_m").at("value").get<double>() / truth.params().k_m - 1) < 0.02);
    // One message for the start and one per iteration, as the stored cost series.
    CHECK(j.at("result").at("iterations") == static_cast<int>(costs.size()) - 1);
    CHECK(j.at("result").at("cost").size() == costs.size());
    // The overlay's series: measured and simulated, at most 1000 points, SI units.
    const nlohmann::json& series = j.at("result").at("fit").at("estimation").at(0).at("series");
    CHECK(series.at("t").size() <= 1000);
    CHECK(series.at("arm").at("measured").size() == series.at("t").size());
    CHECK(j.at("result").at("fit").at("estimation").at(0).at("data") == "run " + std::to_string(run) + " (sweep)");
    // The list, newest first, with a summary.
    const nlohmann::json list = f.get_json("/api/identify");
    CHECK(list.at("total") == 1);
    CHECK(list.at("identifications").at(0).at("summary").at("parameters").contains("b_r"));
    // A client joining after the end gets the cost series and the end.
    fulcrum::test::WsClient late;
    late.connect(f.port, "/ws/identify/" + std::to_string(id));
    std::size_t replayed = 0;
    for (;;) {
        const nlohmann::json m = nlohmann::json::parse(late.read());
        if (m.at("type") != "iteration") {
            CHECK(m.at("status") == "completed");
            break;
        }
        ++replayed;
    }
    CHECK(replayed == costs.size());
}

TEST_CASE("identify over the API: cancelled mid-search, one job at a time (429), bad specs are 400s naming the field",
          "[server][identify][errors]") {
    IdentifyLab f;
    const fulcrum::core::Qube truth;
    fulcrum::test::SyntheticQube o;
    o.duration_s = 8.0;
    o.noise_rad = 0.002;
    const auto imported = f.post("/api/runs/import", import_body(csv_text(fulcrum::test::synthetic_qube(truth, o))));
    REQUIRE(imported.status == 201);
    const std::int64_t run = imported.json_body().at("id");

    SECTION("bad specs") {
        auto r = f.post("/api/identify", {{"plant", "qube"}, {"data", {{{"csv", "/etc/passwd"}}}}});
        CHECK(r.status == 400);
        CHECK(r.json_body().at("field") == "data[0].csv");
        CHECK_THAT(r.json_body().at("error").get<std::string>(), Catch::Contains("POST /api/runs/import"));
        r = f.post("/api/identify", {{"plant", "qube"}, {"data", {{{"run_id", 999}}}}});
        CHECK(r.status == 400);
        CHECK(r.json_body().at("field") == "data[0].run_id");
        r = f.post("/api/identify", {{"plant", "qube"}, {"data", {{{"run_id", run}}}}, {"estimate", {{"b_r", {{"initial", 5}, {"max", 1}}}}}});
        CHECK(r.status == 400);
        CHECK(r.json_body().at("field") == "estimate.b_r.initial");
        CHECK(f.get_json("/api/identify").at("total") == 0);  // nothing refused is stored
    }
    SECTION("a set the data cannot identify: the job fails naming estimate and the trade-off") {
        const auto r = f.post("/api/identify", {{"plant", "qube"}, {"data", {{{"run_id", run}}}},
                                                {"estimate", {{"b_r", {{"initial", 0.005}}}, {"k_m", {{"initial", 0.08}}}}}});
        REQUIRE(r.status == 202);
        const nlohmann::json j = f.wait_identification(r.json_body().at("id"));
        CHECK(j.at("status") == "failed");
        CHECK(j.at("result").at("field") == "estimate");
        CHECK(j.at("result").at("kind") == "not_identifiable");
        CHECK_THAT(j.at("error").get<std::string>(), Catch::Contains("trade off"));
    }
    SECTION("cancel after the first iteration; a second job meanwhile is a 429") {
        nlohmann::json estimate = three_parameters(truth.params());
        estimate["J_r"] = {{"initial", 0.5 * truth.params().J_r}};
        const nlohmann::json spec = {{"plant", "qube"}, {"data", {{{"run_id", run}}}}, {"estimate", estimate},
                                     {"options", {{"max_iterations", 1000}}}};
        const auto started = f.post("/api/identify", spec);
        REQUIRE(started.status == 202);
        const std::int64_t id = started.json_body().at("id");
        fulcrum::test::WsClient ws;
        ws.connect(f.port, "/ws/identify/" + std::to_string(id));
        nlohmann::json m = nlohmann::json::parse(ws.read());
        REQUIRE(m.at("type") == "iteration");
        const auto busy = f.post("/api/identify", spec);
        CHECK(busy.status == 429);
        CHECK(busy.json_body().at("kind") == "busy");
        const auto cancel = f.post("/api/identify/" + std::to_string(id) + "/cancel", nlohmann::json::object());
        CHECK(cancel.status == 202);
        while (m.at("type") == "iteration") m = nlohmann::json::parse(ws.read());
        CHECK(m.at("status") == "cancelled");
        const nlohmann::json j = f.wait_identification(id);
        CHECK(j.at("status") == "cancelled");
        CHECK(j.at("result").at("cancelled") == true);
        CHECK(j.at("result").at("iterations").get<int>() < 20);  // it stopped, it did not run out
        const auto again = f.post("/api/identify/" + std::to_string(id) + "/cancel", nlohmann::json::object());
        CHECK(again.status == 409);
        CHECK(f.post("/api/identify/12345/cancel", nlohmann::json::object()).status == 404);
    }
}

TEST_CASE("identify over the API: runs longer than max_identify_samples together are a 400 naming the run", "[server][identify][errors]") {
    IdentifyLab f(3000);
    const fulcrum::core::Qube truth;
    fulcrum::test::SyntheticQube o;
    o.duration_s = 4.0;  // 2001 samples
    const std::string csv = csv_text(fulcrum::test::synthetic_qube(truth, o));
    const std::int64_t a = f.post("/api/runs/import", import_body(csv)).json_body().at("id");
    const std::int64_t b = f.post("/api/runs/import", import_body(csv)).json_body().at("id");
    const nlohmann::json one = {{"plant", "qube"}, {"data", {{{"run_id", a}}}}, {"estimate", three_parameters(truth.params())}};
    CHECK(f.post("/api/identify", one).status == 202);
    f.wait_identification(1);
    nlohmann::json two = one;
    two["data"].push_back({{"run_id", b}});
    const auto r = f.post("/api/identify", two);
    CHECK(r.status == 400);
    CHECK(r.json_body().at("field") == "data[1].run_id");
    CHECK(r.json_body().at("kind") == "too_large");
    CHECK_THAT(r.json_body().at("error").get<std::string>(), Catch::Contains("max_identify_samples"));
}

TEST_CASE("identify over the API, closed loop: a balancing QUBE run with a PRBS excitation, its stored gain and excitation "
          "in the model's loop, b_r and k_m within 2 %",
          "[server][identify][excitation]") {
    IdentifyLab f;
    // Upright, LQR, a 0.5 V PRBS (0.2-8 Hz) on the command; the sensors ideal so that the
    // recorded loop is the model's (u = -K x + e); fast, not real time.
    const nlohmann::json run = {{"plant", "qube"}, {"duration_s", 8}, {"dt_s", 0.002}, {"x0", {0, 0.05, 0, 0}},
                                {"realtime", false}, {"sensors", {{"ideal", true}}},
                                {"controller", {{"method", "lqr"}, {"Q_diag", {5, 1, 0, 0}}, {"R", 1},
                                                {"excitation", {{"shape", "prbs"}, {"amplitude", 0.5}, {"band_hz", {0.2, 8}}}}}}};
    const auto started = f.post("/api/runs", run);
    INFO(started.body);
    REQUIRE(started.status == 201);
    const std::int64_t id = started.json_body().at("id");
    for (int i = 0; i < 500 && f.get_json("/api/runs/" + std::to_string(id)).at("metrics").is_null(); ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    const nlohmann::json stored = f.get_json("/api/runs/" + std::to_string(id));
    REQUIRE(stored.at("status") == "completed");
    CHECK(stored.at("source") == "simulated");

    const fulcrum::core::Qube truth;
    nlohmann::json estimate = three_parameters(truth.params());
    estimate.erase("b_p");
    const nlohmann::json spec = {{"plant", "qube"}, {"data", {{{"run_id", id}}}}, {"loop", "closed"}, {"estimate", estimate}};
    const auto job = f.post("/api/identify", spec);
    INFO(job.body);
    REQUIRE(job.status == 202);
    const nlohmann::json j = f.wait_identification(job.json_body().at("id"));
    INFO(j.dump());
    REQUIRE(j.at("status") == "completed");
    const nlohmann::json& params = j.at("result").at("parameters");
    CHECK(std::abs(params.at("b_r").at("value").get<double>() / truth.params().b_r - 1) < 0.02);
    CHECK(std::abs(params.at("k_m").at("value").get<double>() / truth.params().k_m - 1) < 0.02);
    CHECK(j.at("result").at("loop") == "closed");
    // Once the initial tilt has settled, the run moves only because of the PRBS: a model loop
    // without the stored run's excitation would sit still and fit well under 99 %.
    for (const char* out : {"arm", "pendulum"})
        CHECK(j.at("result").at("fit").at("estimation").at(0).at("outputs").at(out).at("fit_percent").get<double>() > 99.0);
}
