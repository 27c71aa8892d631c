// fulcrum_test_serve: `fulcrum serve` with the test-only plant registered (tests/web's
// test_plant suite and the server tests start it like the real one: `... serve --port 0`).
#include <cstdio>
#include <string>

#include "cli/serve_command.hpp"
#include "support/test_plant.hpp"

int main(int argc, char** argv) {
    if (argc < 2 || std::string(argv[1]) != "serve") {
        std::fprintf(stderr, "usage: fulcrum_test_serve serve [fulcrum serve options]\n");
        return 2;
    }
    fulcrum::test::register_test_plant();
    return fulcrum::cli::serve_command(argc, argv);
}
