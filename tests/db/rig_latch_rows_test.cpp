// RunStore's rig latches (db/rig_latch_rows.cpp, schema v5) on a real SQLite file: saved, read
// back by a new store on the same file, reset, refused when malformed or when another
// connection holds the file, and the table a v4 file gains by its migration.
#include <catch2/catch.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "db/run_store.hpp"
#include "db_test_support.hpp"

namespace {
using fulcrum::db::Error;
using fulcrum::db::RigLatchRow;
using fulcrum::db::RunStore;
using fulcrum::db::test::Raw;
using fulcrum::db::test::TempDir;
using fulcrum::db::test::tripped_latch;

RigLatchRow idle_rig() {
    RigLatchRow r;
    r.rig_id = "serial-pts-3";
    r.driver = "serial";
    r.address = "/dev/pts/3";
    r.state = "idle";
    r.runs = 1;
    return r;
}

void check_same(const RigLatchRow& got, const RigLatchRow& want) {
    CHECK(got.rig_id == want.rig_id);
    CHECK(got.driver == want.driver);
    CHECK(got.address == want.address);
    CHECK(got.state == want.state);
    CHECK(got.fault == want.fault);
    CHECK(got.fault_at == want.fault_at);
    CHECK(got.run_id == want.run_id);
    CHECK(got.faults == want.faults);
    CHECK(got.runs == want.runs);
    CHECK(got.updated_at.size() == 24);  // 2025-01-31T12:34:56.789Z
}
}  // namespace

TEST_CASE("rig latches: saved, read back by a new store on the file, reset with the counts kept, others untouched",
          "[db][rig_latch]") {
    TempDir dir;
    const std::string path = dir.file();
    {
        RunStore store(path);
        CHECK(store.rig_latches().empty());
        store.save_rig_latch(tripped_latch());
        store.save_rig_latch(idle_rig());
    }
    std::string idle_updated;
    {
        RunStore store(path);
        const auto rows = store.rig_latches();
        REQUIRE(rows.size() == 2);
        check_same(rows[0], idle_rig());  // by rig_id: "serial-pts-3" < "serial-ttyACM0"
        check_same(rows[1], tripped_latch());
        idle_updated = rows[0].updated_at;
    }
    {
        Raw raw(path);  // the file itself, from outside the store
        CHECK(raw.text("SELECT state FROM rig_latches WHERE rig_id='serial-ttyACM0'") == "fault");
        CHECK(raw.integer("SELECT run_id FROM rig_latches WHERE rig_id='serial-ttyACM0'") == 7);
        CHECK(raw.text("SELECT typeof(run_id) || typeof(fault_at) FROM rig_latches WHERE rig_id='serial-pts-3'") ==
              "nullnull");
        CHECK(raw.integer("SELECT count(*) FROM rig_latches") == 2);
    }
    {
        // A reset: the same rig idle, its counts kept; the other rig's row is not written.
        RunStore store(path);
        RigLatchRow reset = tripped_latch();
        reset.state = "idle";
        store.save_rig_latch(reset);  // fault, fault_at and run_id of an idle row are not stored
    }
    RunStore store(path);
    const auto rows = store.rig_latches();
    REQUIRE(rows.size() == 2);
    RigLatchRow want = tripped_latch();
    want.state = "idle";
    want.fault.clear();
    want.fault_at.clear();
    want.run_id = 0;
    check_same(rows[1], want);
    check_same(rows[0], idle_rig());
    CHECK(rows[0].updated_at == idle_updated);
    // Latched again later: the row takes the new fault and count.
    RigLatchRow again = tripped_latch();
    again.run_id = 9;
    again.faults = 3;
    again.fault = "the device's watchdog stopped the motor";
    store.save_rig_latch(again);
    check_same(store.rig_latches()[1], again);
}

TEST_CASE("rig latches: a malformed row is refused naming the field, and nothing is written", "[db][rig_latch]") {
    TempDir dir;
    RunStore store(dir.file());
    struct Case {
        const char* what;
        void (*change)(RigLatchRow&);
        const char* message;
    };
    const std::vector<Case> cases = {
        {"no id", [](RigLatchRow& r) { r.rig_id.clear(); }, "rig_id is empty"},
        {"no driver", [](RigLatchRow& r) { r.driver.clear(); }, "driver is empty"},
        {"no address", [](RigLatchRow& r) { r.address.clear(); }, "address is empty"},
        {"an unknown state", [](RigLatchRow& r) { r.state = "busy"; }, "state \"busy\" is not idle, running or fault"},
        {"running without its run",
         [](RigLatchRow& r) {
             r.state = "running";
             r.run_id = 0;
         },
         "a running rig needs the run on it"},
        {"a fault without its reason", [](RigLatchRow& r) { r.fault.clear(); }, "its reason"},
        {"a fault without its time", [](RigLatchRow& r) { r.fault_at.clear(); }, "its time"},
        {"a fault without its run", [](RigLatchRow& r) { r.run_id = 0; }, "run_id > 0"},
        {"a negative count", [](RigLatchRow& r) { r.faults = -1; }, "counts"},
    };
    for (const auto& c : cases) {
        INFO(c.what);
        RigLatchRow r = tripped_latch();
        c.change(r);
        try {
            store.save_rig_latch(r);
            FAIL("saved a row with " << c.what);
        } catch (const std::invalid_argument& e) {
            CHECK_THAT(e.what(), Catch::Matchers::Contains(c.message));
        }
    }
    CHECK(store.rig_latches().empty());
}

TEST_CASE("rig latches: a save while another connection holds the file is a transient Error and keeps the stored row",
          "[db][rig_latch]") {
    TempDir dir;
    const std::string path = dir.file();
    RunStore store(path);
    store.save_rig_latch(tripped_latch());
    Raw other(path);
    other.exec("BEGIN EXCLUSIVE");
    RigLatchRow reset = tripped_latch();
    reset.state = "idle";
    try {
        store.save_rig_latch(reset);
        FAIL("a reset was stored while another connection held the file");
    } catch (const Error& e) {
        CHECK(e.transient());
        CHECK_THAT(e.what(), Catch::Matchers::StartsWith("store rig latch: "));
    }
    other.exec("ROLLBACK");
    const auto rows = store.rig_latches();
    REQUIRE(rows.size() == 1);
    CHECK(rows[0].state == "fault");
    CHECK(rows[0].run_id == 7);
}

TEST_CASE("rig latches: a file of schema 4 gains the table by its migration and keeps its runs", "[db][rig_latch]") {
    TempDir dir;
    const std::string path = dir.file();
    std::int64_t id = 0;
    {
        RunStore store(path);
        id = store.create_run("before", "seesaw", nlohmann::json::object(),
                              nlohmann::json::array({{{"name", "t"}}, {{"name", "x"}}}));
        store.set_status(id, "completed");
    }
    {
        // Version 4 as shipped: no rig_latches.
        Raw raw(path);
        raw.exec("DROP TABLE rig_latches; PRAGMA user_version=4;");
        CHECK(raw.integer("SELECT count(*) FROM sqlite_master WHERE name='rig_latches'") == 0);
    }
    RunStore store(path);
    CHECK(store.schema_version() == 5);
    CHECK(store.rig_latches().empty());
    CHECK(store.get(id)->status == "completed");
    store.save_rig_latch(tripped_latch());
    CHECK(store.rig_latches().size() == 1);
}
