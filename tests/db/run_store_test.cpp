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
#include <filesystem>
#include <fstream>
#include <sstream>
#include <streambuf>
#include <thread>

#include "db/run_store.hpp"
#include "spec/simulate.hpp"

using fulcrum::db::Error;
using fulcrum::db::RunRow;
using fulcrum::db::RunStore;
using nlohmann::json;

namespace {

// A fresh folder under /tmp, removed with everything in it.
struct TempDir {
    std::filesystem::path path;
    TempDir() {
        char tmpl[] = "/tmp/fulcrum-db-test-XXXXXX";
        const char* p = mkdtemp(tmpl);
        REQUIRE(p != nullptr);
        path = p;
    }
    ~TempDir() {
        std::error_code ec;
        std::filesystem::remove_all(path, ec);
    }
    std::string file(const std::string& name = "fulcrum.db") const { return (path / name).string(); }
};

// A second, raw connection to look at the file from outside the store.
struct Raw {
    sqlite3* db = nullptr;
    explicit Raw(const std::string& path) { REQUIRE(sqlite3_open(path.c_str(), &db) == SQLITE_OK); }
    ~Raw() { sqlite3_close(db); }
    std::string text(const char* sql) {
        sqlite3_stmt* st = nullptr;
        REQUIRE(sqlite3_prepare_v2(db, sql, -1, &st, nullptr) == SQLITE_OK);
        std::string out;
        if (sqlite3_step(st) == SQLITE_ROW && sqlite3_column_text(st, 0))
            out = reinterpret_cast<const char*>(sqlite3_column_text(st, 0));
        sqlite3_finalize(st);
        return out;
    }
    long long integer(const char* sql) { return std::stoll(text(sql)); }
};

std::vector<std::string> columns_13() {
    return {"t",         "x_c",       "theta",  "x_c_dot",  "theta_dot", "u",   "x_c_hat",
            "theta_hat", "x_c_dot_hat", "theta_dot_hat", "x_c_meas", "theta_meas", "mode"};
}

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

// Counts lines written, keeps nothing.
struct LineCounter : std::streambuf {
    std::int64_t lines = 0, bytes = 0;
    std::string last_line, line;
    int overflow(int ch) override {
        if (ch != EOF) put(static_cast<char>(ch));
        return ch;
    }
    std::streamsize xsputn(const char* s, std::streamsize n) override {
        for (std::streamsize i = 0; i < n; ++i) put(s[i]);
        return n;
    }
    void put(char c) {
        ++bytes;
        if (c == '\n') {
            ++lines;
            last_line.swap(line);
            line.clear();
        } else {
            line += c;
        }
    }
};

}  // namespace

TEST_CASE("run store: a fresh file is migrated, in WAL mode, and keeps its data on reopening", "[db]") {
    TempDir dir;
    const auto path = (dir.path / "data" / "sub" / "fulcrum.db").string();  // folders made
    std::int64_t id = 0;
    {
        RunStore store(path);
        CHECK(store.schema_version() == RunStore::kSchemaVersion);
        CHECK(store.interrupted_on_open().empty());
        id = store.create_run("first", "seesaw", json{{"plant", "seesaw"}, {"dt_s", 0.001}},
                              {"t", "x", "mode"});
        const double rows[] = {0, 1.5, 0, 0.001, 2.5, 1};
        REQUIRE(store.append_samples(id, 0, rows, 2, 3));
    }
    {
        Raw raw(path);
        CHECK(raw.integer("PRAGMA user_version") == RunStore::kSchemaVersion);
        CHECK(raw.text("PRAGMA journal_mode") == "wal");
    }
    RunStore again(path);
    CHECK(again.schema_version() == RunStore::kSchemaVersion);
    const auto r = again.get(id);
    REQUIRE(r);
    CHECK(r->name == "first");
    CHECK(r->plant == "seesaw");
    CHECK(r->status == "interrupted");  // it was queued when its store closed
    CHECK(r->spec == json{{"plant", "seesaw"}, {"dt_s", 0.001}});
    CHECK(r->columns == std::vector<std::string>{"t", "x", "mode"});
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
    CHECK_THROWS_AS(RunStore(path), Error);
    try {
        RunStore store(path);
    } catch (const Error& e) {
        CHECK_THAT(e.what(), Catch::Matchers::Contains("newer"));
    }
}

TEST_CASE("run store: deleting a run deletes its samples (foreign keys on)", "[db]") {
    TempDir dir;
    RunStore store(dir.file());
    const auto a = store.create_run("", "qube", json::object(), columns_13());
    const auto b = store.create_run("", "qube", json::object(), columns_13());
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
    const auto id = store.create_run("try 1", "furuta", json{{"a", 1}}, {"t", "u"});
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

    CHECK(store.set_result(id, json::array({json::array({-1.0, 2.0})}), json{{"overruns", 0}},
                           json{{"t_b", 4.5}}));
    CHECK(store.set_result(id, nullptr, nullptr, json{{"t_b", 5.0}}));  // null: unchanged
    r = store.get(id);
    CHECK(r->K == json::array({json::array({-1.0, 2.0})}));
    CHECK(r->timing == json{{"overruns", 0}});
    CHECK(r->metrics == json{{"t_b", 5.0}});

    CHECK(store.rename(id, "swing-up, second try"));
    CHECK(store.get(id)->name == "swing-up, second try");

    // Unknown ids: false / nullopt, never a throw.
    CHECK_FALSE(store.set_status(9999, "running"));
    CHECK_FALSE(store.set_result(9999, json(1), nullptr, nullptr));
    CHECK_FALSE(store.rename(9999, "x"));
    CHECK_FALSE(store.get(9999));
    const double row[] = {0, 1};
    CHECK_FALSE(store.append_samples(9999, 0, row, 1, 2));
    std::ostringstream csv;
    CHECK_FALSE(store.export_csv(9999, csv));
    CHECK(csv.str().empty());

    for (const auto& s : fulcrum::db::statuses()) CHECK(store.set_status(id, s));
}

TEST_CASE("run store: listing is newest first, paged and filtered", "[db]") {
    TempDir dir;
    RunStore store(dir.file());
    std::vector<std::int64_t> ids;
    const char* plants[] = {"seesaw", "qube", "furuta"};
    for (int i = 0; i < 7; ++i) {
        ids.push_back(store.create_run("run " + std::to_string(i), plants[i % 3], json{{"i", i}}, {"t"}));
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
    const auto id = store.create_run("", "seesaw", json::object(), {"t", "x", "mode"});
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

TEST_CASE("run store: CSV export of a small known table", "[db]") {
    TempDir dir;
    RunStore store(dir.file());
    const auto id = store.create_run("", "seesaw", json::object(), {"t", "x_c", "theta", "u", "mode"});
    const double a[] = {0.0,   0.1, -1.5e-7,     1.0 / 3.0, 0,  //
                        0.001, -0.374, 0.212232037043, 6.0,  1};
    const double b[] = {0.0025, 1e21, -0.0, 123456789.123456, 2};
    REQUIRE(store.append_samples(id, 0, a, 2, 5));
    REQUIRE(store.append_samples(id, 2, b, 1, 5));
    std::ostringstream csv;
    REQUIRE(store.export_csv(id, csv));
    const std::string expected =
        "t,x_c,theta,u,mode\n"
        "0.000000,0.1,-1.5e-07,0.3333333333,0\n"
        "0.001000,-0.374,0.212232037,6,1\n"
        "0.002500,1e+21,-0,123456789.1,2\n";
    CHECK(csv.str() == expected);

    // A run with no samples: the header only.
    const auto empty = store.create_run("", "seesaw", json::object(), {"t", "mode"});
    std::ostringstream header;
    REQUIRE(store.export_csv(empty, header));
    CHECK(header.str() == "t,mode\n");
}

TEST_CASE("run store: CSV export is byte-identical to fulcrum simulate --csv", "[db]") {
    const json spec = {{"plant", "seesaw"},
                       {"duration_s", 0.3},
                       {"dt_s", 0.001},
                       {"x0", {-0.374, 0.212232037043, 0, 0}},
                       {"controller", {{"method", "lqr"}, {"Q_diag", {2000, 6000, 0, 0}}, {"R", 10}}},
                       {"actuator", {{"saturation_v", 6}}}};
    const auto sim = fulcrum::spec::simulate(spec);
    std::ostringstream reference;
    fulcrum::spec::write_csv(sim, reference);

    const auto& r = sim.record;
    const int cols = static_cast<int>(sim.columns.size());
    std::vector<double> rows;
    for (std::size_t k = 0; k < r.t.size(); ++k) {
        const auto kk = static_cast<Eigen::Index>(k);
        rows.push_back(r.t[k]);
        for (Eigen::Index i = 0; i < r.x.cols(); ++i) rows.push_back(r.x(kk, i));
        for (Eigen::Index i = 0; i < r.u.cols(); ++i) rows.push_back(r.u(kk, i));
        for (Eigen::Index i = 0; i < r.x_hat.cols(); ++i) rows.push_back(r.x_hat(kk, i));
        for (Eigen::Index i = 0; i < r.y.cols(); ++i) rows.push_back(r.y(kk, i));
        rows.push_back(r.mode[k]);
    }
    REQUIRE(rows.size() == r.t.size() * static_cast<std::size_t>(cols));

    TempDir dir;
    RunStore store(dir.file());
    const auto id = store.create_run("", "seesaw", spec, sim.columns);
    const auto n = static_cast<std::int64_t>(r.t.size());
    for (std::int64_t first = 0; first < n; first += 64) {
        const auto m = std::min<std::int64_t>(64, n - first);
        REQUIRE(store.append_samples(id, first, rows.data() + first * cols, m, cols));
    }
    std::ostringstream exported;
    REQUIRE(store.export_csv(id, exported));
    CHECK(exported.str() == reference.str());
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
    const auto id = store.create_run("", "seesaw", json::object(), {"t", "x", "mode"});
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
    const auto id = store.create_run("", "seesaw", json::object(), {"t", "x", "mode"});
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
    const auto id = store.create_run("", "seesaw", json::object(), {"t", "x", "mode"});
    append_all(store, id, 95, 10, 3);
    std::int64_t next = 0;
    CHECK(read_pieces(store, id, 95, 10, next).empty());
    CHECK(next == 95);
    CHECK(read_pieces(store, id, 1000, 10, next).empty());
    CHECK(next == 1000);
    const auto empty = store.create_run("", "seesaw", json::object(), {"t", "mode"});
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
    const auto id = store.create_run("", "seesaw", json::object(), {"t", "x", "mode"});
    append_all(store, id, 30, 10, 3);
    int calls = 0;
    CHECK(store.read_rows(id, 5, 0, [&](std::int64_t, const double*, std::int64_t, int) {
        ++calls;
        CHECK(store.get(id));
    }) == 30);
    CHECK(calls == 3);
}

TEST_CASE("run store: CSV pieces from read_rows concatenate to export_csv byte for byte", "[db]") {
    TempDir dir;
    RunStore store(dir.file());
    const std::int64_t total = 2345;
    const int cols = 13;
    const auto id = store.create_run("", "seesaw", json::object(), columns_13());
    append_all(store, id, total, 20, cols);  // 20-row chunks, as the lab server writes them
    std::ostringstream exported;
    REQUIRE(store.export_csv(id, exported));

    const auto row = store.get(id);
    REQUIRE(row);
    CHECK(fulcrum::db::csv_header(row->columns) ==
          "t,x_c,theta,x_c_dot,theta_dot,u,x_c_hat,theta_hat,x_c_dot_hat,theta_dot_hat,x_c_meas,theta_meas,mode\n");
    // Pieces of odd sizes that start mid-chunk, as a streaming reader with a row budget sees them.
    for (const std::int64_t budget : {std::int64_t{1}, std::int64_t{7}, std::int64_t{333}, std::int64_t{0}}) {
        std::string csv = fulcrum::db::csv_header(row->columns);
        std::int64_t at = 0;
        for (;;) {
            std::int64_t left = budget;  // slice to exactly `budget` rows, so the next read starts mid-chunk
            const std::int64_t next =
                store.read_rows(id, at, budget, [&](std::int64_t, const double* d, std::int64_t rows, int c) {
                    const std::int64_t take = budget > 0 ? std::min(rows, left) : rows;
                    fulcrum::db::append_csv_rows(csv, row->columns, d, take, c);
                    left -= take;
                });
            REQUIRE(next >= at);
            if (next == at) break;
            at = budget > 0 ? std::min(next, at + budget) : next;
        }
        INFO("budget " << budget);
        CHECK(at == total);
        CHECK(csv == exported.str());
    }
}

TEST_CASE("run store: 20,001 x 13 samples: append throughput and a streamed export", "[db]") {
    TempDir dir;
    RunStore store(dir.file());
    const std::int64_t total = 20001;
    const int cols = 13;
    const auto all = make_rows(0, total, cols);
    const auto id = store.create_run("big", "seesaw", json::object(), columns_13());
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
    CHECK(check_samples(store, id) == total);

    LineCounter counter;
    std::ostream out(&counter);
    const auto t1 = std::chrono::steady_clock::now();
    REQUIRE(store.export_csv(id, out));
    const double e = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
    std::snprintf(msg, sizeof msg, "export 20001 x 13 as CSV: %.1f ms, %.1f MB", e * 1e3,
                  static_cast<double>(counter.bytes) / 1e6);
    WARN(msg);
    CHECK(counter.lines == total + 1);
    CHECK(counter.last_line.rfind("20.000000,", 0) == 0);
    CHECK(counter.last_line.substr(counter.last_line.size() - 2) == ",2");  // 20000 % 3
}

TEST_CASE("run store: several threads write and read at once", "[db]") {
    TempDir dir;
    RunStore store(dir.file());
    const int cols = 13;
    std::vector<std::int64_t> ids;
    for (int i = 0; i < 4; ++i) ids.push_back(store.create_run("", "qube", json::object(), columns_13()));
    std::atomic<bool> failed{false};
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
            } catch (...) {
                failed = true;
            }
        });
    threads.emplace_back([&] {
        try {
            for (int i = 0; i < 50; ++i) {
                store.list(10);
                std::ostringstream sink;
                store.export_csv(ids[static_cast<std::size_t>(i) % ids.size()], sink);
            }
        } catch (...) {
            failed = true;
        }
    });
    for (auto& t : threads) t.join();
    CHECK_FALSE(failed);
    for (auto id : ids) {
        CHECK(store.get(id)->status == "completed");
        CHECK(check_samples(store, id) == 2000);
    }
}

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
            const auto id = store->create_run("crash", "seesaw", json::object(), columns_13());
            store->set_status(id, "running");
            append_all(*store, id, 500, 100, 13);
            const std::int64_t msg = id;
            if (write(fds[1], &msg, sizeof msg) != sizeof msg) _exit(3);
            _exit(0);
        } catch (...) {
            _exit(2);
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
    CHECK_FALSE(r->error.empty());
    CHECK(r->sample_count == 500);
    CHECK(check_samples(store, id) == 500);
    CHECK(store.list(10, 0, "", "interrupted").size() == 1);
}

TEST_CASE("run store: a second store on an open file is refused, naming the holder, and leaves its runs alone",
          "[db]") {
    TempDir dir;
    const auto path = dir.file();
    RunStore store(path);
    const auto id = store.create_run("live", "seesaw", json::object(), columns_13());
    store.set_status(id, "running");
    try {
        RunStore second(path);
        FAIL("a second store opened the same file");
    } catch (const fulcrum::db::Error& e) {
        CHECK_THAT(e.what(), Catch::Matchers::Contains("in use by process " + std::to_string(::getpid())));
        CHECK_THAT(e.what(), Catch::Matchers::Contains("--db"));
    }
    CHECK(store.get(id)->status == "running");  // not marked interrupted by the refused opener
}

TEST_CASE("run store: the lock goes with the store, reopening finds nothing new to interrupt", "[db]") {
    TempDir dir;
    const auto path = dir.file();
    std::int64_t id = 0;
    {
        RunStore store(path);
        id = store.create_run("done", "seesaw", json::object(), columns_13());
        store.set_status(id, "completed");
    }
    RunStore again(path);
    CHECK(again.interrupted_on_open().empty());
    CHECK(again.get(id)->status == "completed");
}

TEST_CASE("run store: a run whose process is SIGKILLed mid-run keeps every committed chunk", "[db][crash]") {
    TempDir dir;
    const auto path = dir.file();
    const int cols = 13;
    const std::int64_t chunk = 100;
    std::int64_t done = 0;
    {
        RunStore store(path);  // closed before the fork
        done = store.create_run("done", "seesaw", json{{"ok", true}}, columns_13());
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
            const auto id = store.create_run("killed", "seesaw", json::object(), columns_13());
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
        } catch (...) {
            _exit(2);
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

TEST_CASE("run store: a run left queued by a dead process is interrupted on open, saying it never started",
          "[db]") {
    TempDir dir;
    const auto path = dir.file();
    std::int64_t queued = 0, done = 0;
    {
        RunStore store(path);
        queued = store.create_run("never started", "seesaw", json::object(), columns_13());
        done = store.create_run("done", "seesaw", json::object(), columns_13());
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
