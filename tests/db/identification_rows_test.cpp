// db/identification_rows.cpp: identifications stored with the runs they used, their end, and
// what a crash leaves of them; the file looked at from outside through a raw connection.
#include <catch2/catch.hpp>

#include "db/run_store.hpp"
#include "db_test_support.hpp"

TEST_CASE("identifications: stored with their runs by role, finished once, listed newest first", "[db][identify]") {
    fulcrum::db::test::TempDir dir;
    const std::string path = dir.file();
    std::int64_t a = 0, b = 0;
    {
        fulcrum::db::RunStore store(path);
        const nlohmann::json spec = {{"plant", "qube"}, {"data", {{{"run_id", 3}}, {{"run_id", 3}}}}};
        a = store.create_identification("dampings", "qube", spec, {3, 3, 4}, {7});
        b = store.create_identification("", "furuta", {{"plant", "furuta"}}, {9}, {});
        CHECK(b > a);
        const auto row = store.get_identification(a);
        REQUIRE(row);
        CHECK(row->status == "running");
        CHECK(row->name == "dampings");
        CHECK(row->plant == "qube");
        CHECK(row->spec == spec);
        CHECK(row->result.is_null());
        CHECK(row->estimation_runs == std::vector<std::int64_t>{3, 4});  // a run named twice is one link
        CHECK(row->validation_runs == std::vector<std::int64_t>{7});
        CHECK_FALSE(row->finished);

        const nlohmann::json result = {{"parameters", {{"b_r", {{"value", 0.0027}}}}}};
        REQUIRE(store.finish_identification(a, "completed", result));
        CHECK_THROWS_AS(store.finish_identification(a, "running", nullptr), std::invalid_argument);
        CHECK_FALSE(store.finish_identification(999, "failed", nullptr, "x"));
        const auto done = store.get_identification(a);
        CHECK(done->status == "completed");
        CHECK(done->result == result);
        CHECK(done->finished);

        const auto list = store.list_identifications(10, 0);
        REQUIRE(list.size() == 2);
        CHECK(list[0].id == b);
        CHECK(list[1].id == a);
        CHECK(list[1].estimation_runs.size() == 2);
        CHECK(store.count_identifications() == 2);
        CHECK(store.list_identifications(1, 1).at(0).id == a);
        CHECK_FALSE(store.get_identification(12345));
    }
    {
        fulcrum::db::test::Raw raw(path);
        CHECK(raw.integer("SELECT count(*) FROM identification_runs") == 4);
        CHECK(raw.text("SELECT status FROM identifications WHERE name='dampings'") == "completed");
    }
    // b was running when its process ended: interrupted on the next open, with the reason.
    fulcrum::db::RunStore again(path);
    const auto lost = again.get_identification(b);
    REQUIRE(lost);
    CHECK(lost->status == "interrupted");
    CHECK(lost->error == "the process ended while the identification was running");
    CHECK(again.get_identification(a)->status == "completed");
}
