#pragma once
// Helpers shared by the tests of db/: a scratch folder, and a raw SQLite connection that looks
// at a file from outside the code under test.
#include <catch2/catch.hpp>
#include <sqlite3.h>
#include <stdlib.h>

#include <filesystem>
#include <string>

#include "db/run_store.hpp"

namespace fulcrum::db::test {

// A rig latched in fault, as the server stores it after a failed run.
inline RigLatchRow tripped_latch() {
    RigLatchRow r;
    r.rig_id = "serial-ttyACM0";
    r.driver = "serial";
    r.address = "/dev/ttyACM0";
    r.state = "fault";
    // A reason as the host words it: quotes, a unit, a non-ASCII character, kept byte for byte.
    r.fault = "the link is lost: no sample for 100 ms (\"timeout\"), 12 \xc2\xb0 past the envelope";
    r.fault_at = "2025-01-31T12:34:56Z";
    r.run_id = 7;
    r.faults = 2;
    r.runs = 5;
    return r;
}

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
    TempDir(const TempDir&) = delete;
    TempDir& operator=(const TempDir&) = delete;
    std::string file(const std::string& name = "fulcrum.db") const { return (path / name).string(); }
};

// A second, raw connection (the C API only, none of db/).
struct Raw {
    sqlite3* db = nullptr;
    explicit Raw(const std::string& path) { REQUIRE(sqlite3_open(path.c_str(), &db) == SQLITE_OK); }
    ~Raw() { sqlite3_close(db); }
    Raw(const Raw&) = delete;
    Raw& operator=(const Raw&) = delete;
    // The first column of the first row, "" when there is none or it is NULL.
    std::string text(const char* sql) {
        sqlite3_stmt* st = nullptr;
        INFO(sql);
        REQUIRE(sqlite3_prepare_v2(db, sql, -1, &st, nullptr) == SQLITE_OK);
        std::string out;
        if (sqlite3_step(st) == SQLITE_ROW && sqlite3_column_text(st, 0))
            out = reinterpret_cast<const char*>(sqlite3_column_text(st, 0));
        sqlite3_finalize(st);
        return out;
    }
    long long integer(const char* sql) { return std::stoll(text(sql)); }
    // Every statement of a script; REQUIREs success.
    void exec(const char* script) {
        char* err = nullptr;
        const int rc = sqlite3_exec(db, script, nullptr, nullptr, &err);
        INFO((err ? err : ""));
        sqlite3_free(err);
        REQUIRE(rc == SQLITE_OK);
    }
};

}  // namespace fulcrum::db::test
