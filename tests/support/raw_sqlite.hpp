#pragma once
// A plain SQLite connection of the test's own to a server's database file, from outside the
// store: to hold its write lock (BEGIN IMMEDIATE / EXCLUSIVE: the store is "busy"), to look at
// the file, or to checkpoint its WAL.
#include <sqlite3.h>

#include <catch2/catch.hpp>
#include <filesystem>
#include <string>

namespace fulcrum::test {

struct RawSqlite {
    sqlite3* db = nullptr;
    explicit RawSqlite(const std::string& path) {
        REQUIRE(sqlite3_open(path.c_str(), &db) == SQLITE_OK);
        sqlite3_busy_timeout(db, 10000);
    }
    ~RawSqlite() { sqlite3_close(db); }
    RawSqlite(const RawSqlite&) = delete;
    RawSqlite& operator=(const RawSqlite&) = delete;

    // Runs `sql`; REQUIREs that it worked (the error in the message).
    void exec(const std::string& sql) {
        char* err = nullptr;
        const int rc = sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &err);
        INFO(sql << ": " << (err ? err : ""));
        sqlite3_free(err);
        REQUIRE(rc == SQLITE_OK);
    }
    // The same, true when it worked (for a statement that may fail, a ROLLBACK after an error).
    bool try_exec(const std::string& sql) {
        return sqlite3_exec(db, sql.c_str(), nullptr, nullptr, nullptr) == SQLITE_OK;
    }
    // Copies the WAL into the file and truncates it to 0 bytes (checked on the file).
    void checkpoint(const std::string& path) {
        // A connection learns that the file is in WAL mode when it first reads it; before
        // that a checkpoint does nothing.
        exec("SELECT count(*) FROM sqlite_master");
        int log = 0, done = 0;
        const int rc = sqlite3_wal_checkpoint_v2(db, nullptr, SQLITE_CHECKPOINT_TRUNCATE, &log, &done);
        INFO("checkpoint: " << sqlite3_errmsg(db));
        REQUIRE(rc == SQLITE_OK);
        REQUIRE(std::filesystem::file_size(path + "-wal") == 0);
    }
};

}  // namespace fulcrum::test
