// db/run_store.hpp: the run repository. Stored values are checked bit for bit against what
// went in (and against a simulation's own recording); the file is checked from outside with
// a raw SQLite connection.
#include <catch2/catch.hpp>

#include <signal.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <sstream>
#include <thread>

#include "core/runtime/csv_writer.hpp"
#include "core/runtime/sample_layout.hpp"
#include "db/run_store.hpp"
#include "db_test_support.hpp"
#include "requests/run_request.hpp"

using fulcrum::db::Error;
using fulcrum::db::RunRow;
using fulcrum::db::RunStore;
using fulcrum::db::test::Raw;
using fulcrum::db::test::TempDir;
using nlohmann::json;

namespace {

// A layout for plain column names: no units, roles by name (enough for the store, which
// keeps the objects as given).
json layout_of(const std::vector<std::string>& names) {
    json out = json::array();
    for (const auto& n : names)
        out.push_back({{"name", n}, {"unit", ""}, {"role", n == "t" ? "time" : n == "mode" ? "mode" : "state"}});
    return out;
}

std::vector<std::string> columns_13() {
    return {"t",         "x_c",         "theta",         "x_c_dot",  "theta_dot",  "u",   "x_c_hat",
            "theta_hat", "x_c_dot_hat", "theta_dot_hat", "x_c_meas", "theta_meas", "mode"};
}

// The cart-pendulum sample layout whose names are columns_13().
fulcrum::core::SampleLayout layout_13() {
    return fulcrum::core::SampleLayout({{"x_c", "m"}, {"theta", "rad"}, {"x_c_dot", "m/s"}, {"theta_dot", "rad/s"}},
                                       {{"u", "V"}}, {{"x_c", "m"}, {"theta", "rad"}});
}

json layout_json_13() { return fulcrum::requests::layout_json(layout_13()); }

// Deterministic sample values: row i, column c.
double value(std::int64_t i, int c, int cols) {
    if (c == 0) return 0.001 * static_cast<double>(i);
    if (c == cols - 1) return static_cast<double>(i % 3);
    return std::sin(0.001 * static_cast<double>(i) * (c + 1)) * (c + 0.5) + 1e-9 * static_cast<double>(i);
}

std::vector<double> make_rows(std::int64_t first, std::int64_t rows, int cols) {
    std::vector<double> v(static_cast<std::size_t>(rows * cols));
    for (std::int64_t r = 0; r < rows; ++r)
        for (int c = 0; c < cols; ++c) v[static_cast<std::size_t>(r * cols + c)] = value(first + r, c, cols);
    return v;
}

void append_all(RunStore& store, std::int64_t id, std::int64_t total, std::int64_t chunk, int cols) {
    for (std::int64_t first = 0; first < total; first += chunk) {
        const auto n = std::min(chunk, total - first);
        const auto rows = make_rows(first, n, cols);
        REQUIRE(store.append_samples(id, first, rows.data(), n, cols));
    }
}

// Every stored row equals value(); returns the number of rows seen.
std::int64_t check_samples(RunStore& store, std::int64_t id) {
    std::int64_t next = 0;
    bool ok = true;
    REQUIRE(store.for_each_chunk(id, [&](std::int64_t first, const double* d, std::int64_t rows, int cols) {
        if (first != next) ok = false;
        for (std::int64_t r = 0; r < rows; ++r)
            for (int c = 0; c < cols; ++c)
                if (d[r * cols + c] != value(first + r, c, cols)) ok = false;
        next = first + rows;
    }));
    CHECK(ok);
    return next;
}

// Every stored double of a run, in row order.
std::vector<double> stored(RunStore& store, std::int64_t id) {
    std::vector<double> out;
    REQUIRE(store.for_each_chunk(id, [&](std::int64_t, const double* d, std::int64_t rows, int cols) {
        out.insert(out.end(), d, d + rows * cols);
    }));
    return out;
}

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

// The first exception message a worker thread saw (threads cannot REQUIRE).
struct FirstError {
    std::mutex mutex;
    std::string message;
    void record(const std::string& m) {
        std::lock_guard<std::mutex> lock(mutex);
        if (message.empty()) message = m;
    }
};

// A seesaw run under LQR, 0.3 s at 1 kHz (301 samples).
const json& short_seesaw_run() {
    static const json spec = {{"plant", "seesaw"},
                              {"duration_s", 0.3},
                              {"dt_s", 0.001},
                              {"x0", {-0.374, 0.212232037043, 0, 0}},
                              {"controller", {{"method", "lqr"}, {"Q_diag", {2000, 6000, 0, 0}}, {"R", 10}}},
                              {"actuator", {{"saturation_v", 6}}}};
    return spec;
}

// The simulation's rows stored in chunks of `chunk`, as the lab server writes them.
std::int64_t store_simulation(RunStore& store, const fulcrum::requests::Simulation& sim, std::int64_t chunk) {
    const auto& rec = *sim.recording;
    const int cols = static_cast<int>(sim.run.layout.width());
    const auto id = store.create_run("", "seesaw", short_seesaw_run(), fulcrum::requests::layout_json(sim.run.layout));
    for (std::int64_t first = 0; first < rec.rows(); first += chunk) {
        const auto m = std::min<std::int64_t>(chunk, rec.rows() - first);
        REQUIRE(store.append_samples(id, first, rec.row(first), m, cols));
    }
    return id;
}

}  // namespace

TEST_CASE("run store: a fresh file is migrated, in WAL mode, and keeps its data on reopening", "[db]") {
    TempDir dir;
    const auto path = (dir.path / "data" / "sub" / "fulcrum.db").string();  // folders made
    const json layout = {{{"name", "t"}, {"unit", "s"}, {"role", "time"}},
                         {{"name", "x"}, {"unit", "m"}, {"role", "state"}},
                         {{"name", "mode"}, {"unit", ""}, {"role", "mode"}}};
    std::int64_t id = 0;
    {
        RunStore store(path);
        CHECK(RunStore::kSchemaVersion == 5);
        CHECK(store.schema_version() == 5);
        CHECK(store.interrupted_on_open().empty());
        id = store.create_run("first", "seesaw", json{{"plant", "seesaw"}, {"dt_s", 0.001}}, layout);
        const double rows[] = {0, 1.5, 0, 0.001, 2.5, 1};
        REQUIRE(store.append_samples(id, 0, rows, 2, 3));
    }
    {
        Raw raw(path);
        CHECK(raw.integer("PRAGMA user_version") == 5);
        CHECK(raw.text("PRAGMA journal_mode") == "wal");
        CHECK(raw.text("SELECT columns FROM runs") == R"(["t","x","mode"])");
        CHECK(json::parse(raw.text("SELECT layout FROM runs")) == layout);
    }
    RunStore again(path);
    CHECK(again.schema_version() == 5);
    const auto r = again.get(id);
    REQUIRE(r);
    CHECK(r->name == "first");
    CHECK(r->plant == "seesaw");
    CHECK(r->status == "interrupted");  // it was queued when its store closed
    CHECK(r->spec == json{{"plant", "seesaw"}, {"dt_s", 0.001}});
    CHECK(r->columns == std::vector<std::string>{"t", "x", "mode"});
    CHECK(r->layout == layout);
    CHECK(r->sample_count == 2);
    CHECK(r->K.is_null());
    CHECK_FALSE(r->started);
    CHECK(r->created.size() == 24);  // 2025-01-31T12:34:56.789Z
}

TEST_CASE("run store: an empty SQLite file is migrated, a newer schema is refused", "[db]") {
    TempDir dir;
    const auto path = dir.file();
    {
        Raw raw(path);
        CHECK(raw.integer("PRAGMA user_version") == 0);
    }
    {
        RunStore store(path);
        CHECK(store.schema_version() == RunStore::kSchemaVersion);
        CHECK(store.count() == 0);
    }
    {
        Raw raw(path);
        raw.text("PRAGMA user_version=99");
    }
    try {
        RunStore store(path);
        FAIL("opened a file of schema version 99");
    } catch (const Error& e) {
        CHECK(std::string(e.what()) == "migrate " + path + ": schema version 99 is newer than this build's " +
                                           std::to_string(RunStore::kSchemaVersion));
    }
    // The refused open released its lock and left the file alone.
    Raw raw(path);
    CHECK(raw.integer("PRAGMA user_version") == 99);
    try {
        RunStore store(path);
        FAIL("opened a file of schema version 99");
    } catch (const Error& e) {
        CHECK_THAT(e.what(), Catch::Matchers::Contains("newer"));  // not "in use": no lock left behind
    }
}

TEST_CASE("run store: a version 1 file is migrated to 3, its runs kept with a null layout", "[db][migration]") {
    TempDir dir;
    const auto path = dir.file();
    {
        // The version 1 schema as shipped (run_store.cpp, migration 0 -> 1), written by hand.
        Raw raw(path);
        raw.exec(R"sql(
CREATE TABLE runs(
  id           INTEGER PRIMARY KEY AUTOINCREMENT,
  created      TEXT NOT NULL,
  name         TEXT NOT NULL DEFAULT '',
  status       TEXT NOT NULL CHECK(status IN ('queued','running','completed',
                                              'stopped','failed','interrupted')),
  plant        TEXT NOT NULL,
  spec         TEXT NOT NULL,
  columns      TEXT NOT NULL,
  K            TEXT,
  timing       TEXT,
  metrics      TEXT,
  error        TEXT NOT NULL DEFAULT '',
  sample_count INTEGER NOT NULL DEFAULT 0,
  started      TEXT,
  finished     TEXT);
CREATE INDEX runs_by_plant  ON runs(plant, id);
CREATE INDEX runs_by_status ON runs(status, id);
CREATE TABLE samples(
  run_id      INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,
  first_index INTEGER NOT NULL,
  row_count   INTEGER NOT NULL,
  cols        INTEGER NOT NULL,
  data        BLOB NOT NULL,
  PRIMARY KEY(run_id, first_index));
PRAGMA user_version=1;
INSERT INTO runs(created, name, status, plant, spec, columns, K, metrics, sample_count, started, finished)
  VALUES('2025-01-31T12:34:56.789Z', 'old', 'completed', 'seesaw', '{"dt_s":0.001}', '["t","x","mode"]',
         '[[-1.5,2]]', '{"t_b":4.5}', 2, '2025-01-31T12:34:56.790Z', '2025-01-31T12:35:16.790Z');
INSERT INTO runs(created, name, status, plant, spec, columns, sample_count, started)
  VALUES('2025-01-31T13:00:00.000Z', 'cut short', 'running', 'qube', '{}', '["t","mode"]', 0,
         '2025-01-31T13:00:00.001Z');
-- rows (0, 1.5, 0) and (0.001, 2.5, 1) as little-endian float64, written out by hand:
-- 1.5 = 0x3FF8000000000000, 0.001 = 0x3F50624DD2F1A9FC, 2.5 = 0x4004000000000000, 1 = 0x3FF0000000000000
INSERT INTO samples VALUES(1, 0, 2, 3,
  X'0000000000000000000000000000F83F0000000000000000FCA9F1D24D62503F0000000000000440000000000000F03F');
)sql");
        CHECK(raw.integer("PRAGMA user_version") == 1);
    }
    RunStore store(path);
    CHECK(store.schema_version() == 5);
    CHECK(store.interrupted_on_open() == std::vector<std::int64_t>{2});  // v1's running run, as always
    const auto old = store.get(1);
    REQUIRE(old);
    CHECK(old->layout.is_null());
    CHECK(old->name == "old");
    CHECK(old->status == "completed");
    CHECK(old->spec == json{{"dt_s", 0.001}});
    CHECK(old->columns == std::vector<std::string>{"t", "x", "mode"});
    CHECK(old->K == json::array({json::array({-1.5, 2})}));
    CHECK(old->metrics == json{{"t_b", 4.5}});
    CHECK(old->finished == std::string("2025-01-31T12:35:16.790Z"));
    CHECK(old->sample_count == 2);
    CHECK(stored(store, 1) == std::vector<double>{0, 1.5, 0, 0.001, 2.5, 1});
    const auto cut = store.get(2);
    REQUIRE(cut);
    CHECK(cut->status == "interrupted");
    CHECK(cut->layout.is_null());
    // The old run takes more rows, and new runs get their layout.
    const double more[] = {0.002, 3.5, 1};
    CHECK(store.append_samples(1, 2, more, 1, 3));
    const auto fresh = store.create_run("new", "seesaw", json::object(), layout_of({"t", "x", "mode"}));
    CHECK(store.get(fresh)->layout == layout_of({"t", "x", "mode"}));
    CHECK(store.count() == 3);

    Raw raw(path);
    CHECK(raw.integer("PRAGMA user_version") == 5);
    CHECK(raw.text("SELECT name FROM pragma_table_info('runs') WHERE cid=14") == "layout");
    CHECK(raw.text("SELECT typeof(layout) FROM runs WHERE id=1") == "null");
}

TEST_CASE("run store: create_run refuses a layout that is not an array of named column objects", "[db]") {
    TempDir dir;
    RunStore store(dir.file());
    auto refusal = [&](const json& layout) -> std::string {
        try {
            store.create_run("", "seesaw", json::object(), layout);
        } catch (const std::invalid_argument& e) {
            return e.what();
        }
        return "(accepted)";
    };
    CHECK(refusal(json::object()) ==
          R"(create_run: layout must be a JSON array of column objects {"name", "unit", "role"}, not object)");
    CHECK(refusal(nullptr) ==
          R"(create_run: layout must be a JSON array of column objects {"name", "unit", "role"}, not null)");
    CHECK(refusal(json::array()) == "create_run: layout is empty (a run has at least one column)");
    // The old columns argument, a list of names, converts to JSON silently: refused at run time.
    CHECK(refusal(std::vector<std::string>{"t", "mode"}) == "create_run: layout[0] must be an object, not string");
    CHECK(refusal(json{{{"name", "t"}}, {{"unit", "V"}}}) == R"(create_run: layout[1] has no "name")");
    CHECK(refusal(json{{{"name", 3}}}) == "create_run: layout[0].name must be a string, not number");
    CHECK(refusal(json{{{"name", "t"}, {"unit", 1}}}) == "create_run: layout[0].unit must be a string, not number");
    CHECK(refusal(json{{{"name", "t"}, {"role", nullptr}}}) == "create_run: layout[0].role must be a string, not null");
    CHECK(store.count() == 0);
    // Only "name" is required; other members are kept as given.
    const json minimal = {{{"name", "t"}}, {{"name", "mode"}, {"note", "as integer"}}};
    const auto id = store.create_run("", "seesaw", json::object(), minimal);
    CHECK(store.get(id)->layout == minimal);
    CHECK(store.get(id)->columns == std::vector<std::string>{"t", "mode"});
}

TEST_CASE("run store: deleting a run deletes its samples (foreign keys on)", "[db]") {
    TempDir dir;
    RunStore store(dir.file());
    const auto a = store.create_run("", "qube", json::object(), layout_json_13());
    const auto b = store.create_run("", "qube", json::object(), layout_json_13());
    append_all(store, a, 1000, 100, 13);
    append_all(store, b, 250, 100, 13);
    Raw raw(dir.file());
    CHECK(raw.integer("SELECT COUNT(*) FROM samples") == 10 + 3);
    CHECK(store.remove(a));
    CHECK_FALSE(store.remove(a));
    CHECK_FALSE(store.get(a));
    CHECK(raw.integer("SELECT COUNT(*) FROM samples") == 3);
    CHECK(check_samples(store, b) == 250);
    CHECK_FALSE(store.for_each_chunk(a, [](std::int64_t, const double*, std::int64_t, int) {}));
}

TEST_CASE("run store: status, timestamps, results and renaming", "[db]") {
    TempDir dir;
    RunStore store(dir.file());
    const auto id = store.create_run("try 1", "furuta", json{{"a", 1}}, layout_of({"t", "u"}));
    CHECK_THROWS_AS(store.set_status(id, "done"), std::invalid_argument);
    CHECK_THROWS_AS(store.set_status(id, ""), std::invalid_argument);
    CHECK(store.get(id)->status == "queued");

    CHECK(store.set_status(id, "running"));
    auto r = store.get(id);
    CHECK(r->status == "running");
    REQUIRE(r->started);
    CHECK_FALSE(r->finished);
    const auto started = *r->started;

    CHECK(store.set_status(id, "failed", "diverged at t = 1.2 s"));
    r = store.get(id);
    CHECK(r->status == "failed");
    CHECK(r->error == "diverged at t = 1.2 s");
    CHECK(r->started == started);
    CHECK(r->finished);

    CHECK(store.set_result(id, json::array({json::array({-1.0, 2.0})}), json{{"overruns", 0}}, json{{"t_b", 4.5}}));
    CHECK(store.set_result(id, nullptr, nullptr, json{{"t_b", 5.0}}));  // null: unchanged
    r = store.get(id);
    CHECK(r->K == json::array({json::array({-1.0, 2.0})}));
    CHECK(r->timing == json{{"overruns", 0}});
    CHECK(r->metrics == json{{"t_b", 5.0}});

    CHECK(store.rename(id, "swing-up, second try"));
    CHECK(store.get(id)->name == "swing-up, second try");

    // Unknown ids: false / nullopt / -1, never a throw.
    CHECK_FALSE(store.set_status(9999, "running"));
    CHECK_FALSE(store.set_result(9999, json(1), nullptr, nullptr));
    CHECK_FALSE(store.rename(9999, "x"));
    CHECK_FALSE(store.get(9999));
    const double row[] = {0, 1};
    CHECK_FALSE(store.append_samples(9999, 0, row, 1, 2));
    int calls = 0;
    CHECK_FALSE(store.for_each_chunk(9999, [&](std::int64_t, const double*, std::int64_t, int) { ++calls; }));
    CHECK(store.read_rows(9999, 0, 0, [&](std::int64_t, const double*, std::int64_t, int) { ++calls; }) == -1);
    CHECK(calls == 0);

    for (const auto& s : fulcrum::db::statuses()) CHECK(store.set_status(id, s));
}

TEST_CASE("run store: listing is newest first, paged and filtered", "[db]") {
    TempDir dir;
    RunStore store(dir.file());
    std::vector<std::int64_t> ids;
    const char* plants[] = {"seesaw", "qube", "furuta"};
    for (int i = 0; i < 7; ++i) {
        ids.push_back(store.create_run("run " + std::to_string(i), plants[i % 3], json{{"i", i}}, layout_of({"t"})));
        if (i % 2) store.set_status(ids.back(), "completed");
    }
    CHECK(store.count() == 7);
    CHECK(store.count("seesaw") == 3);  // 0, 3, 6
    CHECK(store.count("", "completed") == 3);
    CHECK(store.count("seesaw", "completed") == 1);
    CHECK(store.count("nope") == 0);

    auto page1 = store.list(3, 0);
    auto page3 = store.list(3, 6);
    REQUIRE(page1.size() == 3);
    CHECK(page1[0].id == ids[6]);
    CHECK(page1[1].id == ids[5]);
    CHECK(page1[2].id == ids[4]);
    REQUIRE(page3.size() == 1);
    CHECK(page3[0].id == ids[0]);
    CHECK(store.list(3, 7).empty());
    CHECK(store.list(0).size() == 7);

    auto seesaw = store.list(10, 0, "seesaw");
    REQUIRE(seesaw.size() == 3);
    CHECK(seesaw[0].id == ids[6]);
    CHECK(seesaw[2].id == ids[0]);
    CHECK(seesaw[1].spec == json{{"i", 3}});
    CHECK(seesaw[1].layout == layout_of({"t"}));
    auto queued = store.list(10, 0, "", "queued");
    REQUIRE(queued.size() == 4);
    for (const auto& r : queued) CHECK(r.status == "queued");
    auto both = store.list(10, 0, "seesaw", "completed");
    REQUIRE(both.size() == 1);
    CHECK(both[0].id == ids[3]);
}

TEST_CASE("run store: samples must match the columns and be contiguous", "[db]") {
    TempDir dir;
    RunStore store(dir.file());
    const auto id = store.create_run("", "seesaw", json::object(), layout_of({"t", "x", "mode"}));
    const auto rows = make_rows(0, 10, 3);
    CHECK_THROWS_AS(store.append_samples(id, 0, rows.data(), 5, 2), std::invalid_argument);
    CHECK_THROWS_AS(store.append_samples(id, 5, rows.data(), 5, 3), std::invalid_argument);
    REQUIRE(store.append_samples(id, 0, rows.data(), 5, 3));
    CHECK_THROWS_AS(store.append_samples(id, 0, rows.data(), 5, 3), std::invalid_argument);
    CHECK(store.append_samples(id, 5, nullptr, 0, 3));  // empty chunk: nothing to do
    const auto more = make_rows(5, 5, 3);
    REQUIRE(store.append_samples(id, 5, more.data(), 5, 3));
    CHECK(store.get(id)->sample_count == 10);
    CHECK(check_samples(store, id) == 10);
    // A callback may call the store (the lock is not held during it).
    int chunks = 0;
    store.for_each_chunk(id, [&](std::int64_t, const double*, std::int64_t, int) {
        ++chunks;
        CHECK(store.get(id));
    });
    CHECK(chunks == 2);
}

TEST_CASE("run store: stored values come back bit for bit: -0.0, NaN payloads, infinities, 1e21", "[db]") {
    TempDir dir;
    RunStore store(dir.file());
    const auto id = store.create_run("", "seesaw", json::object(), layout_of({"t", "x_c", "theta", "u", "mode"}));
    double nan_payload;
    const std::uint64_t bits = 0x7ff8000000000123ull;
    std::memcpy(&nan_payload, &bits, sizeof bits);
    const double a[] = {0.0,   0.1,    -1.5e-7,        1.0 / 3.0, 0,  //
                        0.001, -0.374, 0.212232037043, 6.0,       1};
    const double b[] = {0.0025,
                        1e21,
                        -0.0,
                        nan_payload,
                        2,  //
                        0.0035,
                        -std::numeric_limits<double>::infinity(),
                        std::numeric_limits<double>::denorm_min(),
                        std::numeric_limits<double>::quiet_NaN(),
                        0};
    REQUIRE(store.append_samples(id, 0, a, 2, 5));
    REQUIRE(store.append_samples(id, 2, b, 2, 5));
    const auto back = stored(store, id);
    REQUIRE(back.size() == 20);
    for (std::size_t k = 0; k < 10; ++k) {
        INFO("value " << k);
        CHECK(same_bits(back[k], a[k]));
        CHECK(same_bits(back[10 + k], b[k]));
    }
    CHECK(std::signbit(back[12]));
}

TEST_CASE("run store: a simulated run is stored bit for bit and formats to the bytes of fulcrum simulate --csv",
          "[db]") {
    const auto sim = fulcrum::requests::simulate(short_seesaw_run());
    const auto& rec = *sim.recording;
    const auto& layout = sim.run.layout;
    const std::size_t w = layout.width();
    REQUIRE(rec.rows() == 301);
    REQUIRE(w == rec.width());

    TempDir dir;
    RunStore store(dir.file());
    const auto id = store_simulation(store, sim, 64);
    const auto row = store.get(id);
    REQUIRE(row);
    CHECK(row->sample_count == rec.rows());
    CHECK(row->columns == layout.names());
    CHECK(row->layout == fulcrum::requests::layout_json(layout));

    // Every double as the loop recorded it.
    const auto back = stored(store, id);
    REQUIRE(back.size() == static_cast<std::size_t>(rec.rows()) * w);
    std::int64_t differ = 0;
    for (std::int64_t k = 0; k < rec.rows(); ++k)
        for (std::size_t c = 0; c < w; ++c)
            if (!same_bits(back[static_cast<std::size_t>(k) * w + c], rec.row(k)[c])) ++differ;
    CHECK(differ == 0);

    // And so the one CSV writer gives the same file from the store as from the simulation.
    std::ostringstream reference;
    fulcrum::requests::write_csv(sim, reference);
    std::string csv;
    fulcrum::core::append_csv_header(csv, layout);
    REQUIRE(store.for_each_chunk(id, [&](std::int64_t, const double* d, std::int64_t rows, int cols) {
        REQUIRE(static_cast<std::size_t>(cols) == w);
        fulcrum::core::append_csv_rows(csv, layout, d, rows);
    }));
    CHECK(csv == reference.str());
}

namespace {
struct Piece {
    std::int64_t first, rows;
    int cols;
    std::vector<double> data;
};

// read_rows into a list of the calls it made; `next` gets its return value.
std::vector<Piece> read_pieces(RunStore& store, std::int64_t id, std::int64_t from, std::int64_t max_rows,
                               std::int64_t& next) {
    std::vector<Piece> pieces;
    next = store.read_rows(id, from, max_rows, [&](std::int64_t first, const double* d, std::int64_t rows, int cols) {
        pieces.push_back({first, rows, cols, std::vector<double>(d, d + rows * cols)});
    });
    return pieces;
}

// Every value of the pieces equals value(); they follow each other from `from` without gaps.
bool pieces_match(const std::vector<Piece>& pieces, std::int64_t from) {
    std::int64_t at = from;
    for (const auto& p : pieces) {
        if (p.first != at || p.rows <= 0) return false;
        for (std::int64_t r = 0; r < p.rows; ++r)
            for (int c = 0; c < p.cols; ++c)
                if (p.data[static_cast<std::size_t>(r * p.cols + c)] != value(p.first + r, c, p.cols)) return false;
        at += p.rows;
    }
    return true;
}
}  // namespace

TEST_CASE("run store: read_rows from row 0 stops after max_rows, rounded up to whole chunks", "[db]") {
    TempDir dir;
    RunStore store(dir.file());
    const auto id = store.create_run("", "seesaw", json::object(), layout_of({"t", "x", "mode"}));
    append_all(store, id, 95, 10, 3);  // chunks at 0, 10, ..., 90 (the last one 5 rows)
    std::int64_t next = 0;
    auto pieces = read_pieces(store, id, 0, 25, next);
    CHECK(next == 30);
    REQUIRE(pieces.size() == 3);
    CHECK(pieces_match(pieces, 0));
    CHECK(pieces[0].rows == 10);

    pieces = read_pieces(store, id, 0, 0, next);  // no limit
    CHECK(next == 95);
    CHECK(pieces.size() == 10);
    CHECK(pieces_match(pieces, 0));
    pieces = read_pieces(store, id, 0, -1, next);
    CHECK(next == 95);

    // Paging with the return value visits every row once.
    std::int64_t at = 0, rows = 0;
    int calls = 0;
    for (;;) {
        const std::int64_t n = read_pieces(store, id, at, 7, next).size();
        if (next == at) break;
        CHECK(n >= 1);
        rows += next - at;
        at = next;
        ++calls;
    }
    CHECK(rows == 95);
    CHECK(calls == 10);
}

TEST_CASE("run store: read_rows from the middle of a chunk slices that chunk", "[db]") {
    TempDir dir;
    RunStore store(dir.file());
    const auto id = store.create_run("", "seesaw", json::object(), layout_of({"t", "x", "mode"}));
    append_all(store, id, 95, 10, 3);
    std::int64_t next = 0;
    auto pieces = read_pieces(store, id, 13, 5, next);
    REQUIRE(pieces.size() == 1);
    CHECK(pieces[0].first == 13);
    CHECK(pieces[0].rows == 7);  // 13 .. 19, the rest of the chunk at 10
    CHECK(pieces[0].cols == 3);
    CHECK(pieces_match(pieces, 13));
    CHECK(next == 20);

    pieces = read_pieces(store, id, 13, 8, next);  // 7 in the first slice, then one whole chunk
    CHECK(pieces.size() == 2);
    CHECK(pieces_match(pieces, 13));
    CHECK(next == 30);

    pieces = read_pieces(store, id, 94, 100, next);  // the last row of the last chunk
    REQUIRE(pieces.size() == 1);
    CHECK(pieces[0].rows == 1);
    CHECK(pieces_match(pieces, 94));
    CHECK(next == 95);

    pieces = read_pieces(store, id, 40, 0, next);  // a chunk boundary: no slicing
    CHECK(pieces.size() == 6);
    CHECK(pieces[0].rows == 10);
    CHECK(pieces_match(pieces, 40));
    CHECK(next == 95);
}

TEST_CASE("run store: read_rows past the end delivers nothing, an unknown run is -1", "[db]") {
    TempDir dir;
    RunStore store(dir.file());
    const auto id = store.create_run("", "seesaw", json::object(), layout_of({"t", "x", "mode"}));
    append_all(store, id, 95, 10, 3);
    std::int64_t next = 0;
    CHECK(read_pieces(store, id, 95, 10, next).empty());
    CHECK(next == 95);
    CHECK(read_pieces(store, id, 1000, 10, next).empty());
    CHECK(next == 1000);
    const auto empty = store.create_run("", "seesaw", json::object(), layout_of({"t", "mode"}));
    CHECK(read_pieces(store, empty, 0, 10, next).empty());
    CHECK(next == 0);
    CHECK(read_pieces(store, 9999, 0, 10, next).empty());
    CHECK(next == -1);
    CHECK(read_pieces(store, 9999, 50, 0, next).empty());
    CHECK(next == -1);
    CHECK_THROWS_AS(store.read_rows(id, -1, 10, [](std::int64_t, const double*, std::int64_t, int) {}),
                    std::invalid_argument);
    // Deleted: gone for read_rows too.
    REQUIRE(store.remove(id));
    CHECK(read_pieces(store, id, 0, 10, next).empty());
    CHECK(next == -1);
}

TEST_CASE("run store: read_rows callbacks run without the lock", "[db]") {
    TempDir dir;
    RunStore store(dir.file());
    const auto id = store.create_run("", "seesaw", json::object(), layout_of({"t", "x", "mode"}));
    append_all(store, id, 30, 10, 3);
    int calls = 0;
    CHECK(store.read_rows(id, 5, 0, [&](std::int64_t, const double*, std::int64_t, int) {
        ++calls;
        CHECK(store.get(id));
    }) == 30);
    CHECK(calls == 3);
}

TEST_CASE("run store: CSV pieces from read_rows concatenate to fulcrum simulate --csv byte for byte", "[db]") {
    // The server's samples.csv stream: header, then read_rows pieces of a row budget, each
    // formatted by core::append_csv_rows.
    const auto sim = fulcrum::requests::simulate(short_seesaw_run());
    const auto& layout = sim.run.layout;
    std::ostringstream reference;
    fulcrum::requests::write_csv(sim, reference);
    TempDir dir;
    RunStore store(dir.file());
    const auto id = store_simulation(store, sim, 20);  // 20-row chunks, as the lab server writes them
    const std::int64_t total = sim.recording->rows();
    // Pieces of odd sizes that start mid-chunk, as a streaming reader with a row budget sees them.
    for (const std::int64_t budget : {std::int64_t{1}, std::int64_t{7}, std::int64_t{33}, std::int64_t{0}}) {
        std::string csv;
        fulcrum::core::append_csv_header(csv, layout);
        std::int64_t at = 0;
        for (;;) {
            std::int64_t left = budget;  // slice to exactly `budget` rows, so the next read starts mid-chunk
            const std::int64_t next =
                store.read_rows(id, at, budget, [&](std::int64_t, const double* d, std::int64_t rows, int) {
                    const std::int64_t take = budget > 0 ? std::min(rows, left) : rows;
                    fulcrum::core::append_csv_rows(csv, layout, d, take);
                    left -= take;
                });
            REQUIRE(next >= at);
            if (next == at) break;
            at = budget > 0 ? std::min(next, at + budget) : next;
        }
        INFO("budget " << budget);
        CHECK(at == total);
        CHECK(csv == reference.str());
    }
}

TEST_CASE("run store: 20,001 x 13 samples: append throughput and a streamed read", "[db]") {
    TempDir dir;
    RunStore store(dir.file());
    const std::int64_t total = 20001;
    const int cols = 13;
    const auto layout = layout_13();
    REQUIRE(layout.names() == columns_13());
    const auto all = make_rows(0, total, cols);
    const auto id = store.create_run("big", "seesaw", json::object(), fulcrum::requests::layout_json(layout));
    store.set_status(id, "running");
    const auto t0 = std::chrono::steady_clock::now();
    for (std::int64_t first = 0; first < total; first += 100) {
        const auto m = std::min<std::int64_t>(100, total - first);
        REQUIRE(store.append_samples(id, first, all.data() + first * cols, m, cols));
    }
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    char msg[160];
    std::snprintf(msg, sizeof msg, "append 20001 x 13 in chunks of 100 (201 transactions): %.1f ms, %.0f rows/s",
                  s * 1e3, static_cast<double>(total) / s);
    WARN(msg);
    store.set_status(id, "completed");
    CHECK(store.get(id)->sample_count == total);

    const auto t1 = std::chrono::steady_clock::now();
    CHECK(check_samples(store, id) == total);
    const double r = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
    std::snprintf(msg, sizeof msg, "read 20001 x 13 back chunk by chunk: %.1f ms", r * 1e3);
    WARN(msg);

    // Streamed as CSV a chunk at a time, never the whole run in memory.
    std::int64_t lines = 0, bytes = 0;
    std::string last_line, text;
    const auto t2 = std::chrono::steady_clock::now();
    REQUIRE(store.for_each_chunk(id, [&](std::int64_t, const double* d, std::int64_t rows, int) {
        text.clear();
        fulcrum::core::append_csv_rows(text, layout, d, rows);
        bytes += static_cast<std::int64_t>(text.size());
        lines += std::count(text.begin(), text.end(), '\n');
        const std::size_t end = text.size() - 1;  // the final '\n'
        const std::size_t before = end == 0 ? std::string::npos : text.rfind('\n', end - 1);
        const std::size_t start = before == std::string::npos ? 0 : before + 1;
        last_line = text.substr(start, end - start);
    }));
    const double e = std::chrono::duration<double>(std::chrono::steady_clock::now() - t2).count();
    std::snprintf(msg, sizeof msg, "format 20001 x 13 as CSV from the store: %.1f ms, %.1f MB", e * 1e3,
                  static_cast<double>(bytes) / 1e6);
    WARN(msg);
    CHECK(lines == total);
    CHECK(last_line.rfind("20.000000,", 0) == 0);
    CHECK(last_line.substr(last_line.size() - 2) == ",2");  // 20000 % 3
}

TEST_CASE("run store: several threads write and read at once", "[db]") {
    TempDir dir;
    RunStore store(dir.file());
    const int cols = 13;
    std::vector<std::int64_t> ids;
    for (int i = 0; i < 4; ++i) ids.push_back(store.create_run("", "qube", json::object(), layout_json_13()));
    std::atomic<bool> failed{false};
    FirstError first_error;
    std::vector<std::thread> threads;
    for (auto id : ids)
        threads.emplace_back([&, id] {
            try {
                store.set_status(id, "running");
                for (std::int64_t first = 0; first < 2000; first += 100) {
                    const auto rows = make_rows(first, 100, cols);
                    if (!store.append_samples(id, first, rows.data(), 100, cols)) failed = true;
                }
                store.set_status(id, "completed");
            } catch (const std::exception& e) {
                first_error.record(std::string("writer: ") + e.what());
                failed = true;
            }
        });
    threads.emplace_back([&] {
        try {
            for (int i = 0; i < 50; ++i) {
                store.list(10);
                const auto id = ids[static_cast<std::size_t>(i) % ids.size()];
                std::int64_t rows = 0, next = 0;
                // Whatever is committed so far, contiguous from row 0.
                store.for_each_chunk(id, [&](std::int64_t first, const double*, std::int64_t n, int) {
                    if (first != next) failed = true;
                    next = first + n;
                    rows += n;
                });
                if (store.read_rows(id, rows / 2, 0, [](std::int64_t, const double*, std::int64_t, int) {}) < rows / 2)
                    failed = true;
            }
        } catch (const std::exception& e) {
            first_error.record(std::string("reader: ") + e.what());
            failed = true;
        }
    });
    for (auto& t : threads) t.join();
    INFO(first_error.message);
    CHECK_FALSE(failed);
    for (auto id : ids) {
        CHECK(store.get(id)->status == "completed");
        CHECK(check_samples(store, id) == 2000);
    }
}

namespace {
// In a forked child: report why it failed, then exit with `code` (no Catch2 there).
[[noreturn]] void child_failed(const std::exception& e, int code) {
    const std::string msg = std::string("child: ") + e.what() + "\n";
    (void)!write(2, msg.data(), msg.size());
    _exit(code);
}
}  // namespace

TEST_CASE("run store: a run whose process _exits mid-run is interrupted with its samples kept", "[db][crash]") {
    TempDir dir;
    const auto path = dir.file();
    int fds[2];
    REQUIRE(pipe(fds) == 0);
    const pid_t pid = fork();
    REQUIRE(pid >= 0);
    if (pid == 0) {
        close(fds[0]);
        try {
            auto* store = new RunStore(path);  // never closed
            const auto id = store->create_run("crash", "seesaw", json::object(), layout_json_13());
            store->set_status(id, "running");
            for (std::int64_t first = 0; first < 500; first += 100) {
                const auto rows = make_rows(first, 100, 13);
                if (!store->append_samples(id, first, rows.data(), 100, 13)) _exit(4);
            }
            const std::int64_t msg = id;
            if (write(fds[1], &msg, sizeof msg) != sizeof msg) _exit(3);
            _exit(0);
        } catch (const std::exception& e) {
            child_failed(e, 2);
        }
    }
    close(fds[1]);
    std::int64_t id = 0;
    CHECK(read(fds[0], &id, sizeof id) == sizeof id);
    close(fds[0]);
    int status = 0;
    REQUIRE(waitpid(pid, &status, 0) == pid);
    REQUIRE(WIFEXITED(status));
    REQUIRE(WEXITSTATUS(status) == 0);

    RunStore store(path);
    CHECK(store.interrupted_on_open() == std::vector<std::int64_t>{id});
    const auto r = store.get(id);
    REQUIRE(r);
    CHECK(r->status == "interrupted");
    CHECK(r->finished);
    CHECK(r->error == "the process ended while the run was running");
    CHECK(r->sample_count == 500);
    CHECK(check_samples(store, id) == 500);
    CHECK(store.list(10, 0, "", "interrupted").size() == 1);
}

TEST_CASE("run store: a second store on an open file is refused, naming the holder, and leaves its runs alone",
          "[db]") {
    TempDir dir;
    const auto path = dir.file();
    RunStore store(path);
    const auto id = store.create_run("live", "seesaw", json::object(), layout_json_13());
    store.set_status(id, "running");
    try {
        RunStore second(path);
        FAIL("a second store opened the same file");
    } catch (const fulcrum::db::Error& e) {
        CHECK(std::string(e.what()) == "open " + path + ": the database is in use by process " +
                                           std::to_string(::getpid()) + " (" + path +
                                           "); stop that server or pass another --db");
    }
    CHECK(store.get(id)->status == "running");  // not marked interrupted by the refused opener
}

TEST_CASE("run store: the lock goes with the store, reopening finds nothing new to interrupt", "[db]") {
    TempDir dir;
    const auto path = dir.file();
    std::int64_t id = 0;
    {
        RunStore store(path);
        id = store.create_run("done", "seesaw", json::object(), layout_json_13());
        store.set_status(id, "completed");
    }
    RunStore again(path);
    CHECK(again.interrupted_on_open().empty());
    CHECK(again.get(id)->status == "completed");
}

TEST_CASE("run store: an in-memory store works without a lock or WAL", "[db]") {
    RunStore a(":memory:");
    RunStore b(":memory:");  // each its own database: no lock to conflict on
    CHECK(a.schema_version() == 5);
    const auto id = a.create_run("", "seesaw", json::object(), layout_of({"t", "x", "mode"}));
    append_all(a, id, 25, 10, 3);
    CHECK(check_samples(a, id) == 25);
    CHECK(b.count() == 0);
}

TEST_CASE("run store: a run whose process is SIGKILLed mid-run keeps every committed chunk", "[db][crash]") {
    TempDir dir;
    const auto path = dir.file();
    const int cols = 13;
    const std::int64_t chunk = 100;
    std::int64_t done = 0;
    {
        RunStore store(path);  // closed before the fork
        done = store.create_run("done", "seesaw", json{{"ok", true}}, layout_json_13());
        store.set_status(done, "running");
        append_all(store, done, 1234, 100, cols);
        store.set_status(done, "completed");
        store.set_result(done, json{{1, 2}}, json{{"dt", 0.001}}, json{{"t_b", 3}});
    }
    const auto before = [&] {
        RunStore store(path);
        return *store.get(done);
    }();

    int fds[2];
    REQUIRE(pipe(fds) == 0);
    const pid_t pid = fork();
    REQUIRE(pid >= 0);
    if (pid == 0) {
        close(fds[0]);
        try {
            RunStore store(path);
            const auto id = store.create_run("killed", "seesaw", json::object(), layout_json_13());
            store.set_status(id, "running");
            std::int64_t msg = id;
            if (write(fds[1], &msg, sizeof msg) != sizeof msg) _exit(3);
            for (std::int64_t first = 0; first < 10'000'000; first += chunk) {
                const auto rows = make_rows(first, chunk, cols);
                store.append_samples(id, first, rows.data(), chunk, cols);
                msg = first + chunk;  // rows committed
                if (write(fds[1], &msg, sizeof msg) != sizeof msg) _exit(3);
            }
            _exit(0);
        } catch (const std::exception& e) {
            child_failed(e, 2);
        }
    }
    close(fds[1]);
    std::int64_t id = 0, acked = 0, msg = 0;
    REQUIRE(read(fds[0], &id, sizeof id) == sizeof id);
    int acks = 0;
    while (acks < 25 && read(fds[0], &msg, sizeof msg) == sizeof msg) {
        acked = msg;
        ++acks;
    }
    kill(pid, SIGKILL);
    while (read(fds[0], &msg, sizeof msg) == sizeof msg) acked = msg;  // until the pipe closes
    close(fds[0]);
    int status = 0;
    REQUIRE(waitpid(pid, &status, 0) == pid);
    CHECK(WIFSIGNALED(status));
    REQUIRE(acked >= 25 * chunk);

    RunStore store(path);
    CHECK(store.interrupted_on_open() == std::vector<std::int64_t>{id});
    const auto r = store.get(id);
    REQUIRE(r);
    CHECK(r->status == "interrupted");
    // Every acknowledged chunk is there; at most one more (committed, killed before the ack).
    CHECK((r->sample_count == acked || r->sample_count == acked + chunk));
    CHECK(check_samples(store, id) == r->sample_count);

    const auto after = store.get(done);
    REQUIRE(after);
    CHECK(after->status == "completed");
    CHECK(after->finished == before.finished);
    CHECK(after->metrics == before.metrics);
    CHECK(after->sample_count == 1234);
    CHECK(check_samples(store, done) == 1234);
}

TEST_CASE("run store: a run left queued by a dead process is interrupted on open, saying it never started", "[db]") {
    TempDir dir;
    const auto path = dir.file();
    std::int64_t queued = 0, done = 0;
    {
        RunStore store(path);
        queued = store.create_run("never started", "seesaw", json::object(), layout_json_13());
        done = store.create_run("done", "seesaw", json::object(), layout_json_13());
        store.set_status(done, "completed");
    }
    RunStore again(path);
    CHECK(again.interrupted_on_open() == std::vector<std::int64_t>{queued});
    const auto r = again.get(queued);
    CHECK(r->status == "interrupted");
    CHECK(r->error == "the process ended before the run started");
    CHECK(r->finished);
    CHECK(again.get(done)->status == "completed");
}

// ---- issue 10: deleting in steps, giving the disk back, the file's cap, interrupted runs --

TEST_CASE("run store: a deleted run is hidden at once, purged in bounded steps, and the disk is given back",
          "[db][delete]") {
    TempDir dir;
    const auto path = (dir.path / "fulcrum.db").string();
    RunStore store(path);
    {
        Raw raw(path);
        CHECK(raw.integer("PRAGMA auto_vacuum") == 2);  // incremental, from the first table on
    }
    const auto keep = store.create_run("keep", "seesaw", json::object(), layout_of({"t", "x", "mode"}));
    const auto big = store.create_run("big", "seesaw", json::object(), layout_of({"t", "x", "mode"}));
    // 200 chunks of 10,000 rows x 3 columns: 48 MB of samples.
    std::vector<double> rows(30000);
    for (std::size_t i = 0; i < rows.size(); ++i) rows[i] = static_cast<double>(i);
    for (int c = 0; c < 200; ++c) REQUIRE(store.append_samples(big, c * 10000, rows.data(), 10000, 3));
    REQUIRE(store.append_samples(keep, 0, rows.data(), 2, 3));
    store.checkpoint();
    const auto size_with = std::filesystem::file_size(path);
    CHECK(size_with > 48'000'000u);

    CHECK(store.mark_deleting(big));
    CHECK_FALSE(store.mark_deleting(big));  // once
    CHECK_FALSE(store.get(big));
    CHECK(store.count() == 1);
    CHECK(store.list().size() == 1);
    CHECK(store.read_rows(big, 0, 10, [](std::int64_t, const double*, std::int64_t, int) {}) == -1);
    CHECK(store.deleting_runs() == std::vector<std::int64_t>{big});
    // 32 chunks a step: 7 steps take the 200 chunks, the 8th the run's row.
    std::vector<std::int64_t> steps;
    while (const std::int64_t n = store.purge_step(big, 32)) steps.push_back(n);
    CHECK(steps == std::vector<std::int64_t>{32, 32, 32, 32, 32, 32, 8});
    CHECK(store.deleting_runs().empty());
    Raw raw(path);
    CHECK(raw.integer(("SELECT COUNT(*) FROM samples WHERE run_id = " + std::to_string(big)).c_str()) == 0);
    CHECK(raw.integer("SELECT COUNT(*) FROM runs") == 1);
    std::int64_t free_pages = 0, rounds = 0;
    while ((free_pages = store.reclaim(64)) > 0) ++rounds;
    CHECK(rounds > 5);  // bounded steps, not one long vacuum
    store.checkpoint();
    const auto size_after = std::filesystem::file_size(path);
    INFO("file " << size_with << " -> " << size_after << " bytes");
    CHECK(size_after < size_with / 10);
    CHECK(stored(store, keep) == std::vector<double>(rows.begin(), rows.begin() + 6));  // the other run is whole
}

TEST_CASE("run store: a capped file refuses growth with SQLITE_FULL, a busy one says so transiently", "[db][faults]") {
    TempDir dir;
    const auto path = (dir.path / "fulcrum.db").string();
    RunStore store(path);
    store.set_max_bytes(4u << 20);  // 4 MiB: 64 pages of 64 KiB
    CHECK(store.max_bytes() == 4u << 20);
    const auto id = store.create_run("r", "seesaw", json::object(), layout_of({"t", "x", "mode"}));
    std::vector<double> rows(3 * 10000, 1.0);  // 240 KB a chunk
    int stored_chunks = 0;
    try {
        for (; stored_chunks < 100; ++stored_chunks)
            store.append_samples(id, stored_chunks * 10000, rows.data(), 10000, 3);
        FAIL("a 24 MB run fit in a 4 MiB file");
    } catch (const Error& e) {
        CHECK(e.full());
        CHECK_FALSE(e.transient());
    }
    CHECK(stored_chunks > 5);
    CHECK(store.get(id)->sample_count == stored_chunks * 10000);  // the failed chunk left nothing behind
    CHECK(store.used_bytes() <= (4u << 20));

    // Another connection holding the write lock: busy, which a retry gets past.
    Raw other(path);
    other.exec("BEGIN EXCLUSIVE");
    fulcrum::db::Database quick(path, fulcrum::db::Database::default_open_flags(), {/*busy_timeout_ms=*/50});
    try {
        quick.exec("CREATE TABLE t(x)", "create t");
        FAIL("wrote through an exclusive lock");
    } catch (const Error& e) {
        CHECK(e.transient());
        CHECK_FALSE(e.full());
    }
    other.exec("COMMIT");
    quick.exec("CREATE TABLE t(x)", "create t");
}

TEST_CASE("run store: an interrupted run's end is its last sample, and unscored ones are found again",
          "[db][recovery]") {
    TempDir dir;
    const auto path = (dir.path / "fulcrum.db").string();
    std::int64_t id = 0;
    {
        RunStore store(path);
        id = store.create_run("r", "seesaw", json::object(), layout_of({"t", "x", "mode"}));
        store.set_status(id, "running");
    }
    {
        RunStore store(path);  // the first process died: interrupted, no metrics
        CHECK(store.interrupted_on_open() == std::vector<std::int64_t>{id});
        CHECK(store.unscored_interrupted() == std::vector<std::int64_t>{id});
    }
    RunStore store(path);  // and so did the one that should have scored it
    CHECK(store.interrupted_on_open().empty());
    CHECK(store.unscored_interrupted() == std::vector<std::int64_t>{id});
    CHECK(store.set_finished_after_start(id, 12.345));
    const auto r = store.get(id);
    Raw raw(path);
    const double span = std::stod(raw.text(
        ("SELECT (julianday(finished) - julianday(started)) * 86400 FROM runs WHERE id = " + std::to_string(id))
            .c_str()));
    CHECK(span == Approx(12.345).margin(0.002));
    store.set_result(id, nullptr, nullptr, json{{"t_b", 1}});
    CHECK(store.unscored_interrupted().empty());
}
