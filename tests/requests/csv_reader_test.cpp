#include <catch2/catch.hpp>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <unistd.h>

#include "requests/column_mapping.hpp"
#include "requests/csv_reader.hpp"
#include "requests/plant_request.hpp"

using Catch::Matchers::Contains;
using fulcrum::requests::CsvTable;
using fulcrum::requests::read_csv;
using fulcrum::requests::RequestError;

namespace {

CsvTable parse(const std::string& text) {
    std::istringstream in(text);
    return read_csv(in, "run.csv");
}

// Expects read_csv to fail naming `field`, with `phrase` in the message.
void expect_error(const std::string& text, const std::string& field, const std::string& phrase) {
    try {
        parse(text);
        FAIL("no error for:\n" << text);
    } catch (const RequestError& e) {
        CHECK(e.field() == field);
        CHECK_THAT(std::string(e.what()), Contains(phrase));
    }
}

}  // namespace

TEST_CASE("csv: comma separated with a header", "[csv]") {
    const CsvTable t = parse("t,theta,u\n0,0.35,1.5\n0.001,-2.5e-3,+1\n");
    REQUIRE(t.names == std::vector<std::string>{"t", "theta", "u"});
    REQUIRE(t.rows() == 2);
    CHECK(t.columns[0] == std::vector<double>{0.0, 0.001});
    CHECK(t.columns[1] == std::vector<double>{0.35, -2.5e-3});
    CHECK(t.columns[2] == std::vector<double>{1.5, 1.0});
    CHECK(t.find("theta") == 1);
    CHECK(t.find("x") == -1);
    CHECK(t.names_list() == "t, theta, u");
}

TEST_CASE("csv: a column with its unit after the name (Fulcrum's own header) is found by the bare name in its unit",
          "[csv]") {
    const CsvTable t = parse("t_s,x_c_m,theta_rad,x_c_dot_m_per_s,theta_hat_rad,u_V,mode,arm_deg\n0,1,2,3,4,5,1,9\n");
    CHECK(t.find("t", "s") == 0);
    CHECK(t.find("x_c", "m") == 1);
    CHECK(t.find("theta", "rad") == 2);
    CHECK(t.find("x_c_dot", "m/s") == 3);
    CHECK(t.find("theta_hat", "rad") == 4);
    CHECK(t.find("u", "V") == 5);
    CHECK(t.find("mode", "") == 6);
    CHECK(t.find("theta_rad", "rad") == 2);  // the exact name first
    CHECK(t.find("theta") == -1);            // without a unit: exact names only
    CHECK(t.find("arm", "rad") == -1);       // arm_deg is not the arm in radians
    CHECK(t.find("arm", "deg") == 7);
}

TEST_CASE("csv: semicolons, tabs, quotes, blank lines, CRLF and a BOM", "[csv]") {
    const CsvTable a = parse("\xEF\xBB\xBF\"t\";\"pendulum angle\";\"a\"\"b\"\r\n\r\n0;1;2\r\n  \r\n1;\"3\";4\r\n");
    REQUIRE(a.names == std::vector<std::string>{"t", "pendulum angle", "a\"b"});
    REQUIRE(a.rows() == 2);
    CHECK(a.columns[1] == std::vector<double>{1.0, 3.0});

    const CsvTable b = parse("t\tx\n0\t 1 \n1\t2\n\n");
    REQUIRE(b.names == std::vector<std::string>{"t", "x"});
    CHECK(b.columns[1] == std::vector<double>{1.0, 2.0});

    // A comma inside a quoted name does not decide the delimiter.
    const CsvTable c = parse("\"x, m\";t\n1;2\n");
    CHECK(c.names == std::vector<std::string>{"x, m", "t"});

    const CsvTable header_only = parse("t,x\n");
    CHECK(header_only.rows() == 0);
}

TEST_CASE("csv: errors name the file, line and column", "[csv]") {
    expect_error("t,theta\n0,1\n\n0.1,abc\n", "theta", "run.csv: line 4, column 'theta': not a number 'abc'");
    expect_error("t,theta\n0,1,2\n", "csv", "line 2: 3 field(s) but the header has 2 column(s)");
    expect_error("t,theta\n0,\n", "theta", "line 2, column 'theta': empty cell");
    expect_error("t,theta\n0,nan\n", "theta", "not finite 'nan'");
    expect_error("t,theta\n0,1e999\n", "theta", "out of range '1e999'");
    expect_error("t,theta\n0,1.5.2\n", "theta", "not a number '1.5.2'");
    expect_error("t,t\n0,1\n", "csv", "column name 't' appears twice");
    expect_error("t,,x\n", "csv", "column 2 has no name");
    expect_error("\"t,x\n", "csv", "unterminated quote");
    expect_error("\n\n", "csv", "the file is empty");
}

TEST_CASE("csv: reading a file, and a missing one", "[csv]") {
    char path[] = "/tmp/fulcrum-csv-test-XXXXXX";
    const int fd = mkstemp(path);
    REQUIRE(fd >= 0);
    close(fd);
    {
        std::ofstream out(path);
        out << "t,y\n";
        for (int k = 0; k < 1000; ++k) out << k * 0.01 << "," << k * k << "\n";
    }
    const CsvTable t = read_csv(std::string(path));
    CHECK(t.rows() == 1000);
    CHECK(t.columns[1][999] == 999.0 * 999.0);
    std::remove(path);

    try {
        read_csv(std::string("/nonexistent/run.csv"));
        FAIL("no error");
    } catch (const RequestError& e) {
        CHECK(e.field() == "csv");
        CHECK(e.kind() == "input");
        CHECK_THAT(std::string(e.what()), Contains("cannot open CSV file \"/nonexistent/run.csv\""));
    }
}

TEST_CASE("csv: a bad cell is quoted short, however long it is", "[csv]") {
    const std::string cell(10000, 'x');
    try {
        parse("t,theta\n0," + cell + "\n");
        FAIL("no error");
    } catch (const RequestError& e) {
        const std::string what = e.what();
        CHECK(e.field() == "theta");
        CHECK_THAT(what, Contains("line 2, column 'theta': not a number 'xxxx"));
        CHECK_THAT(what, Contains("...'"));
        CHECK(what.size() < 200);
    }
}

TEST_CASE("csv: a value its unit makes infinite is an error naming the column and the row (identify's reading)",
          "[csv][units]") {
    std::string text = "t,arm_rev,pend_rad,u\n";
    for (int k = 1; k <= 20; ++k) text += std::to_string(k) + "," + (k == 12 ? "1e308" : "0.25") + ",0.1,0\n";
    const CsvTable table = parse(text);
    const auto plant = fulcrum::requests::plant_from_json({{"plant", "qube"}});
    const nlohmann::json request = {{"columns", {{"outputs", {{"arm", "arm_rev"}, {"pendulum", "pend_rad"}}}}},
                                    {"units", {{"arm_rev", "rev"}}}};
    const auto mapping = fulcrum::requests::column_mapping_from_json(request, *plant, false);
    try {
        fulcrum::requests::map_columns(*plant, table, "run.csv", mapping, true);
        FAIL("no error: 1e308 rev was taken as a number of radians");
    } catch (const RequestError& e) {
        CHECK(e.field() == "columns.outputs.arm");
        CHECK(e.kind() == "non_finite");
        CHECK_THAT(std::string(e.what()),
                   Contains("column 'arm_rev' row 12") && Contains("1e+308 rev is not finite in rad"));
    }
    // The rows before it, scaled and finite.
    text = "t,arm_rev,pend_rad,u\n1,0.25,0.1,0\n2,0.5,0.1,0\n";
    const auto ok = fulcrum::requests::map_columns(*plant, parse(text), "run.csv", mapping, true);
    CHECK(ok.y(1, 0) == Approx(3.14159265358979).epsilon(1e-12));
}
