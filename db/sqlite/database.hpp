#pragma once
// fulcrum::db::Database — one SQLite connection, owned (RAII): opened by the constructor,
// closed by the destructor after its cached statements are finalized.
//
// It owns:
//   * opening: sqlite3_open_v2 with the given SQLITE_OPEN_* flags (default read-write,
//     create; no URI file names: a "file:" path is refused unless the flags have
//     SQLITE_OPEN_URI), then the connection setup of DatabaseSettings below —
//     extended result codes, busy timeout, journal_mode, foreign_keys, synchronous;
//   * the statement cache: every SQL text is compiled once (sqlite3_prepare_v3 with
//     SQLITE_PREPARE_PERSISTENT: it lives as long as the connection) and reused; callers use
//     a cached statement only through the Statement guard (statement.hpp), which resets it;
//   * exec(script): fixed schema text (several statements, no values), not cached — for
//     migrations and pragmas; SQL built from values never goes through it.
// It does not own transactions (transaction.hpp) or schema versions (migrate.hpp).
//
// Not thread-safe: one thread at a time (its owner serializes; RunStore holds a mutex).
// Failures throw db::Error naming the operation (error.hpp).
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <unordered_map>

struct sqlite3;
struct sqlite3_stmt;

namespace fulcrum::db {

enum class Synchronous { off, normal, full };

struct DatabaseSettings {
    // A writer waits up to this long for another connection's lock instead of failing at
    // once with SQLITE_BUSY.
    int busy_timeout_ms = 5000;
    // journal_mode=WAL: readers do not block the writer nor it them. An on-disk file that
    // will not take it is an Error; an in-memory database keeps its "memory" journal.
    bool wal = true;
    // foreign_keys=ON: REFERENCES ... ON DELETE CASCADE is enforced (SQLite's default is off).
    bool foreign_keys = true;
    // synchronous=NORMAL with WAL: a committed transaction survives a process crash (kill -9);
    // the last ones may be lost on power loss, the file is never corrupted.
    Synchronous synchronous = Synchronous::normal;
};

class Database {
public:
    // SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE (no SQLITE_OPEN_URI).
    static int default_open_flags();

    // Opens `path` (":memory:", a file name, or a "file:" URI when open_flags has
    // SQLITE_OPEN_URI, else refused) and sets the connection up.
    // Throws Error("open <path>", ...) when it cannot be opened, or naming the setting that
    // failed.
    explicit Database(const std::string& path, int open_flags = default_open_flags(),
                      const DatabaseSettings& settings = DatabaseSettings());
    ~Database();
    Database(const Database&) = delete;
    Database& operator=(const Database&) = delete;

    const std::string& path() const { return path_; }
    // True for an in-memory or temporary database (SQLite reports no file name for it).
    bool in_memory() const;
    // The raw connection, for the C API (include <sqlite3.h> and link SQLite yourself).
    sqlite3* handle() const { return db_.get(); }

    // Runs every statement of `script` in turn, each prepared, stepped to its end and
    // finalized. For fixed schema text only.
    void exec(const char* script, const std::string& operation);

    // rowid of the last successful INSERT on this connection.
    std::int64_t last_insert_rowid() const;
    // Rows changed by the last INSERT, UPDATE or DELETE.
    std::int64_t changes() const;
    // Statements in the cache (distinct SQL texts prepared so far).
    std::size_t cached_statements() const { return cache_.size(); }

private:
    friend class Statement;
    struct Close {
        void operator()(sqlite3* db) const;
    };
    struct Finalize {
        void operator()(sqlite3_stmt* st) const;
    };
    struct Cached {
        std::unique_ptr<sqlite3_stmt, Finalize> stmt;
        bool in_use = false;  // a Statement guard holds it
    };
    // The cached statement for `sql`, prepared on first use and marked in use. Throws
    // std::logic_error when a guard already holds it (a nested use would reset it under
    // the outer one).
    Cached& acquire(const char* sql, const char* operation);

    std::string path_;
    // Declared before cache_ so that the statements are finalized before the connection
    // closes.
    std::unique_ptr<sqlite3, Close> db_;
    std::unordered_map<std::string, Cached> cache_;
};

}  // namespace fulcrum::db
