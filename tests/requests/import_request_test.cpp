// The import's reading (requests/import_request.hpp): the CSV straight from the body's JSON
// string (escapes decoded as it is read, no copy), the row cap and the memory budget while reading.
#include "requests/import_request.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "core/plants/plant_registry.hpp"
#include "core/runtime/csv_writer.hpp"
#include "core/runtime/recording.hpp"
#include "requests/design.hpp"

using Catch::Matchers::Contains;
using fulcrum::requests::ImportLimits;
using fulcrum::requests::parse_import_body;
using fulcrum::requests::prepare_import;
using fulcrum::requests::PreparedImport;
using fulcrum::requests::RequestError;

namespace {

const nlohmann::json kColumns = {
    {"t", "time_ms"}, {"outputs", {{"arm", "arm_deg"}, {"pendulum", "pend"}}}, {"input", "volts"}};
const nlohmann::json kUnits = {{"time_ms", "ms"}, {"arm_deg", "deg"}};

nlohmann::json request_with(const std::string& csv) {
    return {{"plant", "qube"}, {"file", "a.csv"}, {"csv", csv}, {"columns", kColumns}, {"units", kUnits}};
}

std::vector<double> all_values(const PreparedImport& p) {
    std::vector<double> v;
    for (const auto& c : p.chunks) v.insert(v.end(), c.begin(), c.end());
    return v;
}

}  // namespace

TEST_CASE("import body: the CSV read from the escaped JSON string equals the parsed one", "[import]") {
    // CRLF, a tab-free semicolon file, quoted names with \u escapes and a surrogate pair,
    // digits written as \u0031, "nan" for an unknown pendulum.
    const std::string csv =
        "\xEF\xBB\xBF\"time_ms\";\"arm_deg\";\"pend\";\"volts\";\"note \xC3\xA9\xF0\x9F\x98\x80\"\r\n"
        "0;1.5;0.1;1;7\r\n\r\n1;2.5;nan;1.25;8\r\n2;\"3\";0.3;-1;inf\r\n";
    const std::string text = request_with(csv).dump();  // nlohmann escapes \r \n and the quotes
    std::string escaped = text;
    // Write some characters as \u escapes, as another client might.
    const auto at = escaped.find("1.25");
    REQUIRE(at != std::string::npos);
    escaped.replace(at, 1, "\\u0031");
    const auto body = parse_import_body(escaped, 64);
    REQUIRE(body.csv_escaped);
    CHECK(body.request.at("csv") == "");
    const ImportLimits limits{100, {}};
    const PreparedImport a = prepare_import(body, limits);
    const PreparedImport b = prepare_import(nlohmann::json::parse(text), limits);
    REQUIRE(a.row_count == 3);
    REQUIRE(b.row_count == 3);
    const auto va = all_values(a), vb = all_values(b);
    REQUIRE(va.size() == vb.size());
    for (std::size_t i = 0; i < va.size(); ++i) CHECK((va[i] == vb[i] || (std::isnan(va[i]) && std::isnan(vb[i]))));
    const std::size_t w = a.layout.width();
    CHECK(va[a.layout.time_col()] == 0.0);
    CHECK(va[w + a.layout.time_col()] == Approx(1e-3));
    CHECK(va[w + a.layout.input_col(0)] == 1.25);
    CHECK(std::isnan(va[w + a.layout.measurement_col(1)]));  // nan: unknown
    CHECK(va[2 * w + a.layout.measurement_col(0)] == Approx(3.0 * M_PI / 180.0));
}

TEST_CASE("import body: what the scan does not take apart is parsed whole, bad JSON is still a 400", "[import]") {
    // An escaped key: not found by the scan, read by nlohmann.
    const std::string csv = "time_ms,arm_deg,pend,volts\n0,1,2,3\n1,1,2,3\n";
    std::string text = request_with(csv).dump();
    text.replace(text.find("\"csv\""), 5, "\"c\\u0073v\"");
    auto body = parse_import_body(text, 64);
    CHECK_FALSE(body.csv_escaped);
    CHECK(prepare_import(body, ImportLimits{10, {}}).row_count == 2);
    // A raw control character in the string, a lone surrogate, nesting past the depth.
    for (const std::string& bad : {std::string("{\"plant\": \"qube\", \"csv\": \"t\x01\"}"),
                                   std::string("{\"plant\": \"qube\", \"csv\": \"t\\ud800\"}"),
                                   std::string("{\"plant\": \"qube\", \"csv\": \"t\", \"x\": [[[[1]]]]}")}) {
        try {
            parse_import_body(bad, 3);
            FAIL("no error for " << bad);
        } catch (const RequestError& e) {
            CHECK(e.field() == "body");
        }
    }
}

TEST_CASE("import: the row cap and the memory budget are checked while reading", "[import]") {
    std::string csv = "time_ms,arm_deg,pend,volts\n";
    for (int k = 0; k < 25000; ++k) csv += std::to_string(k) + ",1,2,3\n";
    const std::string text = request_with(csv).dump();  // the body the view reads
    const auto body = parse_import_body(text, 64);
    // The cap: refused at the row past it.
    try {
        prepare_import(body, ImportLimits{12000, {}});
        FAIL("no error");
    } catch (const RequestError& e) {
        CHECK(e.field() == "csv");
        CHECK(e.kind() == "too_large");
        CHECK_THAT(std::string(e.what()),
                   Contains("more than 12000 rows") && Contains("line 12002") && Contains("max_samples_per_run"));
    }
    // The budget: told of each chunk before it is taken (and of the metrics' signals).
    std::vector<std::size_t> asked;
    const PreparedImport p = prepare_import(body, ImportLimits{25000, [&](std::size_t b) { asked.push_back(b); }});
    CHECK(p.row_count == 25000);
    REQUIRE(p.chunks.size() == 3);
    REQUIRE(asked.size() >= 3);
    const std::size_t chunk_bytes = 10000 * p.layout.width() * sizeof(double);
    CHECK(asked[0] == chunk_bytes);
    CHECK(asked[2] == chunk_bytes);
    // A budget that refuses the second chunk stops the reading there.
    int calls = 0;
    CHECK_THROWS_WITH(prepare_import(body, ImportLimits{25000,
                                                        [&](std::size_t) {
                                                            if (++calls == 2) throw std::runtime_error("budget passed");
                                                        }}),
                      Contains("budget passed"));
    CHECK(calls == 2);
}

TEST_CASE("import: a recording with held rows, exported as CSV and imported, has the same rows marked held",
          "[import][held]") {
    // The recording a hardware run makes: the plant's layout with the held column.
    const auto plant = fulcrum::core::make_plant("qube");
    const fulcrum::core::SampleLayout layout = fulcrum::requests::plant_layout(*plant).with_held();
    const std::int64_t N = 300;
    fulcrum::core::Recording rec(layout, N);
    std::vector<bool> want(N, false);
    for (std::int64_t k = 0; k < N; ++k) {
        double* row = rec.next_slot();
        REQUIRE(row);
        Eigen::VectorXd u(1), y(2), xh = Eigen::VectorXd::Zero(4);
        u << 0.01 * static_cast<double>(k % 17);
        y << 0.001 * static_cast<double>(k), 3.1 - 0.0005 * static_cast<double>(k);
        want[static_cast<std::size_t>(k)] = k % 7 == 2 || k == N - 1;
        layout.pack(0.002 * static_cast<double>(k), nullptr, u, xh, y, 0, want[static_cast<std::size_t>(k)], row);
        rec.publish();
    }
    std::ostringstream csv;
    fulcrum::core::write_csv(rec, csv);
    CHECK(csv.str().substr(0, csv.str().find('\n')).size() > 5);
    CHECK_THAT(csv.str().substr(0, csv.str().find('\n')), Catch::EndsWith(",mode,held"));
    const PreparedImport p = prepare_import(nlohmann::json{{"plant", "qube"}, {"file", "run.csv"}, {"csv", csv.str()}},
                                            ImportLimits{1000, {}});
    REQUIRE(p.row_count == N);
    REQUIRE(p.layout.has_held());
    CHECK(p.layout.names() == layout.names());
    const std::vector<double> v = all_values(p);
    const std::size_t w = p.layout.width();
    long marked = 0, wrong = 0, differ = 0;
    for (std::int64_t k = 0; k < N; ++k) {
        const double h = v[static_cast<std::size_t>(k) * w + p.layout.held_col()];
        marked += h == 1.0 ? 1 : 0;
        wrong += h != (want[static_cast<std::size_t>(k)] ? 1.0 : 0.0) ? 1 : 0;
        for (std::size_t c : {p.layout.measurement_col(0), p.layout.measurement_col(1), p.layout.input_col(0)})
            differ += v[static_cast<std::size_t>(k) * w + c] != rec.row(k)[c] ? 1 : 0;
    }
    CHECK(marked == 44);  // rows 2, 9, ..., 296 and the last
    CHECK(wrong == 0);
    CHECK(differ == 0);
}

TEST_CASE(
    "import: a held column with anything but 0 or 1 is a 400 naming the row and the column, and without it there is no "
    "held column",
    "[import][held]") {
    for (const std::string bad : {"2", "0.5", "nan", "-1"}) {
        const std::string csv = "time_ms,arm_deg,pend,volts,held\n0,1,2,3,0\n1,1,2,3,1\n2,1,2,3," + bad + "\n";
        try {
            prepare_import(request_with(csv), ImportLimits{100, {}});
            FAIL("accepted " << bad);
        } catch (const RequestError& e) {
            CHECK(e.field() == "csv");
            CHECK(e.kind() == "value");
            CHECK_THAT(std::string(e.what()),
                       Contains("a.csv: line 4 (data row 3), column \"held\": '" + bad + "' is not 0 or 1"));
        }
    }
    const PreparedImport p =
        prepare_import(request_with("time_ms,arm_deg,pend,volts\n0,1,2,3\n1,1,2,3\n"), ImportLimits{100, {}});
    CHECK_FALSE(p.layout.has_held());
    CHECK(p.layout.names().back() == "mode");
}
