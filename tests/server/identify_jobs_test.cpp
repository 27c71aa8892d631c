// server/run_import and server/identify_jobs end to end: a measured run imported from CSV,
// stored and exported like any run, then identified from the store over the real API, the
// cost streamed over a real WebSocket, cancelled, refused when busy; the store's rows checked.
// The data are synthetic QUBE runs with known parameters (tests/support/synthetic_qube.hpp).
#include <sqlite3.h>

#include <atomic>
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
#include "support/raw_sqlite.hpp"
#include "support/serve_fixture.hpp"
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
    for (Eigen::Index k = 0; k < e.t.size(); ++k)
        out << e.t(k) * 1e3 << "," << e.y(k, 0) / kImportDeg << "," << e.y(k, 1) << "," << e.u(k) << "\n";
    return out.str();
}

nlohmann::json import_body(const std::string& csv) {
    return {{"plant", "qube"},
            {"name", "sweep"},
            {"file", "sweep.csv"},
            {"csv", csv},
            {"columns",
             {{"t", "time_ms"}, {"outputs", {{"arm", "arm_deg"}, {"pendulum", "pend_rad"}}}, {"input", "volts"}}},
            {"units", {{"time_ms", "ms"}, {"arm_deg", "deg"}}}};
}

nlohmann::json three_parameters(const fulcrum::core::QubeParams& p) {
    return {{"b_r", {{"initial", 2.5 * p.b_r}, {"min", 1e-5}, {"max", 0.1}}},
            {"b_p", {{"initial", 0.4 * p.b_p}}},
            {"k_m", {{"initial", 2.0 * p.k_m}, {"tied", {"k_t"}}}}};
}

}  // namespace

TEST_CASE(
    "import: a CSV in ms and degrees becomes a stored run (source imported) that lists, exports and replays in SI",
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

TEST_CASE("import errors: 400 naming the field, the line and the column, nothing stored",
          "[server][identify][errors]") {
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

TEST_CASE(
    "identify over the API: from a stored run, the cost streamed over the WebSocket, the result stored with the run",
    "[server][identify]") {
    IdentifyLab f;
    const fulcrum::core::Qube truth;
    fulcrum::test::SyntheticQube o;
    o.duration_s = 6.0;
    const auto imported = f.post("/api/runs/import", import_body(csv_text(fulcrum::test::synthetic_qube(truth, o))));
    REQUIRE(imported.status == 201);
    const std::int64_t run = imported.json_body().at("id");

    const nlohmann::json spec = {{"plant", "qube"},
                                 {"name", "dampings"},
                                 {"data", {{{"run_id", run}}}},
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
        r = f.post(
            "/api/identify",
            {{"plant", "qube"}, {"data", {{{"run_id", run}}}}, {"estimate", {{"b_r", {{"initial", 5}, {"max", 1}}}}}});
        CHECK(r.status == 400);
        CHECK(r.json_body().at("field") == "estimate.b_r.initial");
        CHECK(f.get_json("/api/identify").at("total") == 0);  // nothing refused is stored
    }
    SECTION("a set the data cannot identify: the job fails naming estimate and the trade-off") {
        const auto r =
            f.post("/api/identify", {{"plant", "qube"},
                                     {"data", {{{"run_id", run}}}},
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
        const nlohmann::json spec = {{"plant", "qube"},
                                     {"data", {{{"run_id", run}}}},
                                     {"estimate", estimate},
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

TEST_CASE("identify over the API: runs longer than max_identify_samples together are a 400 naming the run",
          "[server][identify][errors]") {
    IdentifyLab f(3000);
    const fulcrum::core::Qube truth;
    fulcrum::test::SyntheticQube o;
    o.duration_s = 4.0;  // 2001 samples
    const std::string csv = csv_text(fulcrum::test::synthetic_qube(truth, o));
    const std::int64_t a = f.post("/api/runs/import", import_body(csv)).json_body().at("id");
    const std::int64_t b = f.post("/api/runs/import", import_body(csv)).json_body().at("id");
    const nlohmann::json one = {
        {"plant", "qube"}, {"data", {{{"run_id", a}}}}, {"estimate", three_parameters(truth.params())}};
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

TEST_CASE(
    "identify over the API, closed loop: a balancing QUBE run with a PRBS excitation, its stored gain and excitation "
    "in the model's loop, b_r and k_m within 2 %",
    "[server][identify][excitation]") {
    IdentifyLab f;
    // Upright, LQR, a 0.5 V PRBS (0.2-8 Hz) on the command; the sensors ideal so that the
    // recorded loop is the model's (u = -K x + e); fast, not real time.
    const nlohmann::json run = {{"plant", "qube"},
                                {"duration_s", 8},
                                {"dt_s", 0.002},
                                {"x0", {0, 0.05, 0, 0}},
                                {"realtime", false},
                                {"sensors", {{"ideal", true}}},
                                {"controller",
                                 {{"method", "lqr"},
                                  {"Q_diag", {5, 1, 0, 0}},
                                  {"R", 1},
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
    const nlohmann::json spec = {
        {"plant", "qube"}, {"data", {{{"run_id", id}}}}, {"loop", "closed"}, {"estimate", estimate}};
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
        CHECK(j.at("result").at("fit").at("estimation").at(0).at("outputs").at(out).at("fit_percent").get<double>() >
              99.0);
}

// ---- issue 19: bounded jobs against the real `fulcrum serve` process -----------------------

namespace {

using fulcrum::test::ServeFixture;

// A second connection to the server's file from this (another) process, holding its write
// lock while it lives (BEGIN IMMEDIATE), as another program would.
struct WriteLock {
    fulcrum::test::RawSqlite raw;
    explicit WriteLock(const std::string& path) : raw(path) { raw.exec("BEGIN IMMEDIATE"); }
    ~WriteLock() { raw.try_exec("ROLLBACK"); }
};

// The pendulum hanging at rest, the input 0, `rows` samples `dt_ms` apart (time_ms may jump:
// `times_ms` overrides the even spacing).
std::string resting_csv(int rows, double dt_ms, const std::vector<double>& times_ms = {}) {
    std::ostringstream out;
    out << std::setprecision(17) << "time_ms,arm_deg,pend_rad,volts\n";
    for (int k = 0; k < rows; ++k)
        out << (times_ms.empty() ? k * dt_ms : times_ms[static_cast<std::size_t>(k)]) << ",0,3.141592653589793,0\n";
    return out.str();
}

std::int64_t import_run(ServeFixture& s, const std::string& csv) {
    const auto r = s.post("/api/runs/import", import_body(csv));
    INFO(r.body);
    REQUIRE(r.status == 201);
    return r.json_body().at("id").get<std::int64_t>();
}

// A fit whose every model evaluation takes seconds: 300 samples 0.1 s apart at max_step_s
// 1e-5 are 10,000 RK4 substeps a sample (the default max_substeps_per_sample, allowed),
// 3 million an evaluation on the Sensitivity scalar.
nlohmann::json slow_spec(std::int64_t run) {
    return {{"plant", "qube"},
            {"data", {{{"run_id", run}}}},
            {"estimate", {{"b_r", {{"initial", 0.005}, {"min", 1e-5}, {"max", 0.1}}}}},
            {"options", {{"max_step_s", 1e-5}}}};
}

nlohmann::json identification(ServeFixture& s, std::int64_t id) {
    return fulcrum::test::get(s.port, "/api/identify/" + std::to_string(id)).json_body();
}

// Polls until the job is no longer running or `timeout_s` passes; the seconds it took.
double wait_not_running(ServeFixture& s, std::int64_t id, double timeout_s, nlohmann::json& j) {
    const auto t0 = std::chrono::steady_clock::now();
    for (;;) {
        j = identification(s, id);
        if (j.value("status", "") != "running" || fulcrum::test::seconds_since(t0) > timeout_s)
            return fulcrum::test::seconds_since(t0);
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
}

// The WebSocket's messages until "done" or `timeout_s`: the read runs on a thread of its own
// and the socket is shut when the time passes (a blocking read has no timeout of its own).
nlohmann::json read_until_done(fulcrum::test::WsClient& ws, double timeout_s) {
    nlohmann::json done;
    std::atomic<bool> over{false};
    std::thread reader([&] {
        try {
            for (int i = 0; i < 100'000; ++i) {
                const nlohmann::json m = nlohmann::json::parse(ws.read());
                if (m.value("type", "") == "done") {
                    done = m;
                    break;
                }
            }
        } catch (const std::exception&) {
            // the socket was shut by the timeout below, or the server closed it: no done
        }
        over = true;
    });
    const auto t0 = std::chrono::steady_clock::now();
    while (!over && fulcrum::test::seconds_since(t0) < timeout_s)
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    if (!over) {
        boost::system::error_code ec;
        fulcrum::test::beast::get_lowest_layer(ws.ws).socket().shutdown(boost::asio::ip::tcp::socket::shutdown_both,
                                                                        ec);
    }
    reader.join();
    return done;
}

}  // namespace

TEST_CASE("identify: a gap in t past max_substeps_per_sample is a 400 naming the entry and the limit, estimate {} too",
          "[server][identify][errors][issue19]") {
    ServeFixture s;
    // Rows at t = 0, 1e5 and 2e5 s: 1e8 substeps of 1 ms a sample, before issue 19 hours of a core.
    const std::int64_t gap = import_run(s, resting_csv(3, 0, {0, 1e8, 2e8}));
    for (const nlohmann::json& estimate : {nlohmann::json{{"b_r", {{"initial", 0.005}}}}, nlohmann::json::object()}) {
        INFO(estimate.dump());
        const auto r =
            s.post("/api/identify", {{"plant", "qube"}, {"data", {{{"run_id", gap}}}}, {"estimate", estimate}});
        INFO(r.body);
        CHECK(r.status == 400);
        const nlohmann::json j = nlohmann::json::parse(r.body, nullptr, false);
        CHECK(j.value("field", "") == "data[0]");
        CHECK(j.value("kind", "") == "too_large");
        CHECK_THAT(j.value("error", ""), Catch::Contains("max_substeps_per_sample") && Catch::Contains("10000") &&
                                             Catch::Contains("between rows 0 and 1"));
    }
    // Nothing was started: the list is empty.
    CHECK(fulcrum::test::get(s.port, "/api/identify").json_body().at("total") == 0);
    // The limit is a limit: raised, the same data are accepted (and the job cancelled at once).
    ServeFixture raised({"--limit", "max_substeps_per_sample=1000000000"});
    const std::int64_t again = import_run(raised, resting_csv(3, 0, {0, 1e8, 2e8}));
    const auto ok = raised.post(
        "/api/identify", {{"plant", "qube"}, {"data", {{{"run_id", again}}}}, {"estimate", nlohmann::json::object()}});
    INFO(ok.body);
    REQUIRE(ok.status == 202);
    const std::int64_t id = ok.json_body().at("id");
    CHECK(raised.post("/api/identify/" + std::to_string(id) + "/cancel", nlohmann::json::object()).status == 202);
    nlohmann::json j;
    wait_not_running(raised, id, 10, j);
    CHECK(j.at("status") == "cancelled");
}

TEST_CASE("identify: a job whose model evaluations take seconds is cancelled within 1 s",
          "[server][identify][issue19]") {
    ServeFixture s;
    const std::int64_t run = import_run(s, resting_csv(300, 100));
    const auto started = s.post("/api/identify", slow_spec(run));
    INFO(started.body);
    REQUIRE(started.status == 202);
    const std::int64_t id = started.json_body().at("id");
    std::this_thread::sleep_for(std::chrono::milliseconds(500));  // inside the first evaluation
    REQUIRE(identification(s, id).at("status") == "running");
    const auto t0 = std::chrono::steady_clock::now();
    REQUIRE(s.post("/api/identify/" + std::to_string(id) + "/cancel", nlohmann::json::object()).status == 202);
    nlohmann::json j;
    const double latency_s = wait_not_running(s, id, 30, j);
    (void)t0;
    WARN("cancel to status " << j.value("status", "") << ": " << latency_s << " s");
    CHECK(j.at("status") == "cancelled");
    CHECK(latency_s < 1.0);
    CHECK(j.at("result").at("cancelled") == true);
    CHECK(j.at("result").at("parameters").contains("b_r"));  // the estimate so far
}

TEST_CASE("identify while another process holds the write lock answers 503 busy, as runs do",
          "[server][identify][store][issue19]") {
    ServeFixture s;
    const std::int64_t run = import_run(s, resting_csv(50, 10));
    {
        WriteLock other(s.db);
        const auto r =
            s.post("/api/identify",
                   {{"plant", "qube"}, {"data", {{{"run_id", run}}}}, {"estimate", nlohmann::json::object()}});
        INFO(r.body);
        CHECK(r.status == 503);
        CHECK(nlohmann::json::parse(r.body, nullptr, false).value("kind", "") == "busy");
        // The runs API says the same.
        CHECK(s.post("/api/runs", fulcrum::test::seesaw_run(1, false)).status == 503);
    }
    // Released: the same request is taken.
    const auto r = s.post("/api/identify",
                          {{"plant", "qube"}, {"data", {{{"run_id", run}}}}, {"estimate", nlohmann::json::object()}});
    CHECK(r.status == 202);
}

TEST_CASE(
    "identify: an end the store cannot take is retried, and one it never takes ends the job, the WebSocket gets done",
    "[server][identify][store][issue19]") {
    ServeFixture s;
    const std::int64_t run = import_run(s, resting_csv(300, 100));
    SECTION("the store busy for 1 s: the end is stored when it is released") {
        const auto started = s.post("/api/identify", slow_spec(run));
        REQUIRE(started.status == 202);
        const std::int64_t id = started.json_body().at("id");
        std::this_thread::sleep_for(std::chrono::milliseconds(300));
        {
            WriteLock other(s.db);
            REQUIRE(s.post("/api/identify/" + std::to_string(id) + "/cancel", nlohmann::json::object()).status == 202);
            std::this_thread::sleep_for(std::chrono::seconds(1));
        }
        nlohmann::json j;
        wait_not_running(s, id, 10, j);
        CHECK(j.at("status") == "cancelled");
        CHECK_FALSE(j.contains("stored"));
        CHECK(s.stop());
        s.start();  // the stored row, not memory
        CHECK(identification(s, id).at("status") == "cancelled");
    }
    SECTION("the store busy for good: the job ends failed in memory, the WebSocket gets done") {
        const auto started = s.post("/api/identify", slow_spec(run));
        REQUIRE(started.status == 202);
        const std::int64_t id = started.json_body().at("id");
        fulcrum::test::WsClient ws;
        ws.connect(s.port, "/ws/identify/" + std::to_string(id));
        std::this_thread::sleep_for(std::chrono::milliseconds(300));
        nlohmann::json done, j;
        {
            WriteLock other(s.db);
            REQUIRE(s.post("/api/identify/" + std::to_string(id) + "/cancel", nlohmann::json::object()).status == 202);
            done = read_until_done(ws, 15);
            wait_not_running(s, id, 15, j);
        }
        INFO(done.dump());
        REQUIRE(done.value("type", "") == "done");
        CHECK(done.at("status") == "failed");
        CHECK_THAT(done.value("error", ""), Catch::Contains("could not be stored"));
        CHECK(j.at("status") == "failed");
        CHECK(j.value("stored", true) == false);
        CHECK_THAT(j.value("error", ""), Catch::Contains("could not be stored"));
        // Released, then stopped: the end kept in memory goes to the store at the stop.
        CHECK(s.stop());
        s.start();
        CHECK(identification(s, id).at("status") == "failed");
    }
}
