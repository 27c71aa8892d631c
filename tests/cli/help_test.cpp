// `fulcrum --help`, `fulcrum help` and `fulcrum CMD --help` / `-h` for every command the CLI's
// own usage lists: the usage on stdout, nothing on stderr, exit 0 — never an "unknown argument"
// error, nor a spec file called "--help". The list is read from `fulcrum help`, so a command
// added there without a --help fails here.
#include <catch2/catch.hpp>

#include <sys/wait.h>

#include <algorithm>
#include <chrono>
#include <sstream>
#include <string>
#include <vector>

#include "support/child_process.hpp"

using Catch::Matchers::Contains;
using Catch::Matchers::StartsWith;
using fulcrum::test::Child;
using fulcrum::test::TempDir;

namespace {

struct Ran {
    int exit_code = -1;  // -1: did not exit by itself within 20 s, or by a signal
    std::string out, err;
};

Ran run(const std::vector<std::string>& args) {
    static int n = 0;
    const TempDir dir;  // also the cwd: whatever a command might write lands here
    Child c(args, dir.path, "help" + std::to_string(++n));
    int status = 0;
    Ran r;
    if (c.wait_exit(std::chrono::seconds(20), status) && WIFEXITED(status)) r.exit_code = WEXITSTATUS(status);
    r.out = c.out();
    r.err = c.err();
    return r;
}

// The commands of `fulcrum help`: the first word of each line of its "commands:" block that
// starts with two spaces and a letter (continuation lines are indented further).
std::vector<std::string> listed_commands(const std::string& usage) {
    std::vector<std::string> commands;
    std::istringstream in(usage);
    std::string line;
    bool in_block = false;
    while (std::getline(in, line)) {
        if (line == "commands:") {
            in_block = true;
            continue;
        }
        if (!in_block) continue;
        if (line.empty()) break;
        if (line.size() > 2 && line.compare(0, 2, "  ") == 0 && line[2] != ' ')
            commands.push_back(line.substr(2, line.find(' ', 2) - 2));
    }
    return commands;
}

}  // namespace

TEST_CASE("fulcrum --help, -h and help print the usage on stdout and exit 0", "[cli][help]") {
    for (const std::string& flag : {"--help", "-h", "help"}) {
        INFO("fulcrum " << flag);
        const Ran r = run({flag});
        CHECK(r.exit_code == 0);
        CHECK_THAT(r.out, StartsWith("usage: fulcrum <command>"));
        CHECK(r.err.empty());
    }
}

TEST_CASE("every command the usage lists answers --help and -h with its usage, exit 0", "[cli][help]") {
    const Ran help = run({"help"});
    REQUIRE(help.exit_code == 0);
    const std::vector<std::string> commands = listed_commands(help.out);
    INFO("listed: " << help.out);
    // Independent of the parsing above: the commands docs/cli.md documents are all found.
    for (const char* known :
         {"design", "simulate", "c2d", "identify", "metrics", "serve", "virtual-device", "version", "help"})
        CHECK(std::find(commands.begin(), commands.end(), known) != commands.end());
    for (const std::string& command : commands) {
        for (const std::string& flag : {"--help", "-h"}) {
            INFO("fulcrum " << command << " " << flag);
            const Ran r = run({command, flag});
            INFO("stdout: " << r.out << "\nstderr: " << r.err);
            CHECK(r.exit_code == 0);
            CHECK_THAT(r.out, StartsWith(command == "help" ? "usage: fulcrum <command>" : "usage: fulcrum " + command));
            CHECK_THAT(r.out, !Contains("\"error\""));
            CHECK(r.err.empty());
        }
    }
}

TEST_CASE("--help after other arguments still prints the usage, and a flag's value named --help is a value",
          "[cli][help]") {
    const Ran serve = run({"serve", "--port", "0", "--help"});
    CHECK(serve.exit_code == 0);
    CHECK_THAT(serve.out, StartsWith("usage: fulcrum serve"));
    CHECK_THAT(serve.out, !Contains("listening on"));
    const Ran metrics = run({"metrics", "--band", "0.1", "-h"});
    CHECK(metrics.exit_code == 0);
    CHECK_THAT(metrics.out, StartsWith("usage: fulcrum metrics"));
    // simulate's --csv takes the next word as its file: no usage, the missing spec is the error.
    const Ran simulate = run({"simulate", "--csv", "--help"});
    CHECK(simulate.exit_code == 2);
    CHECK_THAT(simulate.out, Contains("\"error\""));
}
