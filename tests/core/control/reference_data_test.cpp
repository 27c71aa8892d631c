#include <catch2/catch.hpp>

#include <fstream>
#include <nlohmann/json.hpp>

#include "support/seed_values.hpp"

// tests/data/seed-values.json is a copy of shared/reference/seed-values.json so a clone
// tests without the shared folder. Where the shared folder sits beside the clone (the team's
// machines and CI), the copy must still equal it.
TEST_CASE("the test copy of the seed values equals shared/reference when that is present", "[reference]") {
    std::ifstream shared(FULCRUM_SHARED_REFERENCE);
    if (!shared) {
        WARN("no " FULCRUM_SHARED_REFERENCE " beside this clone; comparing the copy with itself is pointless");
        CHECK(fulcrum::test::seed_values().contains("seesaw"));
        return;
    }
    CHECK(nlohmann::json::parse(shared) == fulcrum::test::seed_values());
}
