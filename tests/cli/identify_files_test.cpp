// `fulcrum identify` and the files it is pointed at: only regular files are read as CSV (not
// /dev/zero, a FIFO, a folder), a line longer than requests::kMaxCsvLineBytes (1 MiB) is refused
// after that much, and an error quotes at most 40 characters of a bad cell or a column name,
// never the file's content. Run through support/child_process.hpp (FULCRUM_TEST_CLI may name an
// older build, to see these fail there).
#include <catch2/catch.hpp>

#include <sys/stat.h>
#include <sys/wait.h>

#include <chrono>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "support/child_process.hpp"

using Catch::Matchers::Contains;
using fulcrum::test::Child;
using fulcrum::test::TempDir;
using nlohmann::json;

namespace {

struct Ran {
    int exit_code = -1;  // -1: still running after the timeout (then killed), or a signal
    std::string out;
    json j;  // stdout as JSON (null when it is not)
};

// `fulcrum identify SPEC` on a seesaw validation of `csv` (cart_cm, tilt_deg against time_s).
Ran identify(const TempDir& dir, const std::string& csv, std::chrono::seconds timeout = std::chrono::seconds(30)) {
    static int n = 0;
    const json spec = {{"plant", "seesaw"},
                       {"data", {{{"csv", csv}}}},
                       {"columns", {{"t", "time_s"}, {"outputs", {{"x_c", "cart_cm"}, {"theta", "tilt_deg"}}}}},
                       {"units", {{"cart_cm", "cm"}, {"tilt_deg", "deg"}}},
                       {"loop", "closed"},
                       {"controller", {{"K", {{72.5807, -44.0340, 4.2323, -13.9846}}}, {"u_limit_v", 6}}},
                       {"estimate", json::object()}};
    const std::string spec_path = dir.path + "/spec" + std::to_string(++n) + ".json";
    std::ofstream(spec_path) << spec.dump();
    Child c({"identify", spec_path}, dir.path, "identify" + std::to_string(n));
    int status = 0;
    Ran r;
    if (c.wait_exit(timeout, status) && WIFEXITED(status)) r.exit_code = WEXITSTATUS(status);
    r.out = c.out();
    r.j = json::parse(r.out, nullptr, false);
    if (r.j.is_discarded()) r.j = nullptr;
    return r;
}

std::string error_of(const Ran& r) { return r.j.is_object() ? r.j.value("error", "") : ""; }

}  // namespace

TEST_CASE("fulcrum identify refuses a FIFO and a folder as CSV by the field that names them",
          "[cli][identify][files]") {
    const TempDir dir;
    const std::string fifo = dir.path + "/run.csv";
    REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
    for (const std::string& odd : {fifo, dir.path}) {
        INFO(odd);
        const Ran r = identify(dir, odd, std::chrono::seconds(15));  // a FIFO read would wait for a writer
        INFO(r.out);
        CHECK(r.exit_code == 2);
        CHECK(r.j["field"] == "data[0].csv");
        CHECK(r.j["kind"] == "input");
        CHECK(error_of(r) == "\"" + odd + "\" is not a regular file; a CSV file is needed");
    }
}

// Not run against an older build: that one reads /dev/zero's endless line into memory.
TEST_CASE("fulcrum identify refuses /dev/zero at once", "[cli][identify][files][devzero]") {
    const TempDir dir;
    const auto start = std::chrono::steady_clock::now();
    const Ran r = identify(dir, "/dev/zero", std::chrono::seconds(15));
    INFO(r.out);
    CHECK(r.exit_code == 2);
    CHECK(r.j["field"] == "data[0].csv");
    CHECK(error_of(r) == "\"/dev/zero\" is not a regular file; a CSV file is needed");
    CHECK(std::chrono::steady_clock::now() - start < std::chrono::seconds(10));
}

TEST_CASE("fulcrum identify refuses a line past 1 MiB and quotes none of it", "[cli][identify][files]") {
    const TempDir dir;
    const std::string csv = dir.path + "/long.csv";
    {
        std::ofstream out(csv, std::ios::binary);
        out << "time_s,cart_cm,tilt_deg\n0,1,2\n";
        out << std::string((std::size_t{1} << 20) + 1, '7') << ",1,2\n";  // line 3: one byte too many
    }
    const Ran r = identify(dir, csv);
    INFO(r.out.substr(0, 2000));
    CHECK(r.exit_code == 2);
    CHECK(r.j["field"] == "data[0].csv");
    CHECK(error_of(r) == csv + ": line 3 is longer than 1048576 bytes; is this a CSV file?");
    CHECK(r.out.size() < 1000);

    // Exactly 1 MiB is a line (here a number too long to be finite: refused as such, by its column).
    {
        std::ofstream out(csv, std::ios::binary | std::ios::trunc);
        out << "time_s,cart_cm,tilt_deg\n0,1,2\n" << std::string((std::size_t{1} << 20) - 4, '7') << ",1,2\n";
    }
    const Ran exact = identify(dir, csv);
    INFO(exact.out.substr(0, 2000));
    CHECK(exact.exit_code == 2);
    CHECK_THAT(error_of(exact),
               Contains("line 3, column 'time_s': number out of range '7777777777777777777777777777777777777777...'"));
    CHECK(exact.out.size() < 1000);
}

TEST_CASE("fulcrum identify quotes at most 40 characters of a bad cell or a column name", "[cli][identify][files]") {
    const TempDir dir;
    const std::string csv = dir.path + "/passwd.csv";
    // As /etc/passwd read as CSV would be: one column, named after its first line.
    const std::string first = "root:x:0:0:root:/root:/bin/bash:and-a-longer-tail-of-the-first-line";
    const std::string second = "daemon:x:1:1:daemon:/usr/sbin:/usr/sbin/nologin:and-more";
    std::ofstream(csv) << first << "\n" << second << "\n";
    Ran r = identify(dir, csv);
    INFO(r.out);
    CHECK(r.exit_code == 2);
    CHECK(r.j["field"] == "data[0].csv");
    CHECK(error_of(r) ==
          csv + ": line 2, column '" + first.substr(0, 40) + "...': not a number '" + second.substr(0, 40) + "...'");
    CHECK_THAT(r.out, !Contains(first.substr(40)));
    CHECK_THAT(r.out, !Contains(second.substr(40)));

    // A column name in the columns' list of "no column": cut the same way. UTF-8 is cut at a
    // character's start: 39 ASCII bytes, then a two-byte "é" that would straddle byte 40.
    const std::string name = std::string(39, 'n') + "\xC3\xA9" + "-tail";
    std::ofstream(csv, std::ios::trunc) << "time_s,cart_cm," << name << "\n0,1,2\n0.001,1,2\n";
    r = identify(dir, csv);
    INFO(r.out);
    CHECK(r.exit_code == 2);
    CHECK(r.j["field"] == "columns.outputs.theta");
    CHECK_THAT(error_of(r), Contains("its columns: time_s, cart_cm, " + std::string(39, 'n') + "..."));
    CHECK_THAT(r.out, !Contains("-tail"));
}

// Not run against an older build either: it reads the spec /dev/zero into memory for ever.
TEST_CASE("a spec file is read up to 16 MiB: /dev/zero as SPEC is refused, a folder too", "[cli][files][devzero]") {
    const TempDir dir;
    for (const std::string& command : {"identify", "design"}) {
        INFO(command);
        const auto start = std::chrono::steady_clock::now();
        Child c({command, "/dev/zero"}, dir.path, std::string("zero-") + command);
        int status = 0;
        REQUIRE(c.wait_exit(std::chrono::seconds(20), status));
        CHECK(WEXITSTATUS(status) == 2);
        const json e = json::parse(c.out(), nullptr, false);
        REQUIRE(e.is_object());
        CHECK(e["field"] == "SPEC");
        CHECK(e["error"] == "spec \"/dev/zero\" is larger than 16 MiB; is it a spec file?");
        CHECK(std::chrono::steady_clock::now() - start < std::chrono::seconds(15));
    }
    Child c({"design", dir.path}, dir.path, "folder");
    int status = 0;
    REQUIRE(c.wait_exit(std::chrono::seconds(20), status));
    CHECK(WEXITSTATUS(status) == 2);
    const json e = json::parse(c.out(), nullptr, false);
    REQUIRE(e.is_object());
    CHECK(e["field"] == "SPEC");
    CHECK(e["error"] == "spec file \"" + dir.path + "\" is a directory");
}
