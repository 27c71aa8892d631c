#include "db/sqlite/database.hpp"

#include <sqlite3.h>

#include <stdexcept>

#include "db/sqlite/error.hpp"
#include "db/sqlite/statement.hpp"

namespace fulcrum::db {

void Database::Close::operator()(sqlite3* db) const {
    // _v2: should a statement still be alive the connection becomes a zombie and closes with
    // it, rather than the call failing with SQLITE_BUSY and leaking it.
    sqlite3_close_v2(db);
}

void Database::Finalize::operator()(sqlite3_stmt* st) const { sqlite3_finalize(st); }

// No SQLITE_OPEN_URI: a path is a file's name, never "file:...?vfs=...&nolock=1" (a name the
// one-process lock, db/file_lock.hpp, would not see, with options that could switch SQLite's
// own locking off).
int Database::default_open_flags() { return SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE; }

Database::Database(const std::string& path, int open_flags, const DatabaseSettings& settings) : path_(path) {
    // Refused rather than left to SQLite: a build or a process with URI names on globally
    // (SQLITE_USE_URI, SQLITE_CONFIG_URI) would read it as a URI without the flag.
    if (!(open_flags & SQLITE_OPEN_URI) && path.rfind("file:", 0) == 0)
        throw Error("open " + path, "\"" + path.substr(0, 60) + (path.size() > 60 ? "..." : "") +
                                        "\" is a file: URI, which is not taken for a database path; pass --db "
                                        "the file's path (e.g. ./data/fulcrum.db)");
    sqlite3* raw = nullptr;
    const int rc = sqlite3_open_v2(path.c_str(), &raw, open_flags, nullptr);
    // Owned at once: even a failed open usually returns a handle that must be closed. Every
    // throw below closes it through db_ (and finalizes cached statements through cache_).
    db_.reset(raw);
    if (rc != SQLITE_OK) throw_sqlite_error(raw, "open " + path, rc);

    sqlite3_extended_result_codes(raw, 1);
    const int busy = sqlite3_busy_timeout(raw, settings.busy_timeout_ms);
    if (busy != SQLITE_OK) throw_sqlite_error(raw, "set busy timeout", busy);
    exec("PRAGMA page_size=65536", "set page_size");
    if (settings.wal) {
        Statement st(*this, "PRAGMA journal_mode=WAL", "set journal_mode");
        const std::string mode = st.step() ? st.text(0) : std::string();
        if (mode != "wal" && !in_memory())
            throw Error("set journal_mode", "WAL refused, journal_mode is \"" + mode + "\"");
    }
    exec(settings.foreign_keys ? "PRAGMA foreign_keys=ON" : "PRAGMA foreign_keys=OFF", "set foreign_keys");
    switch (settings.synchronous) {
        case Synchronous::off: exec("PRAGMA synchronous=OFF", "set synchronous"); break;
        case Synchronous::normal: exec("PRAGMA synchronous=NORMAL", "set synchronous"); break;
        case Synchronous::full: exec("PRAGMA synchronous=FULL", "set synchronous"); break;
    }
}

Database::~Database() = default;

bool Database::in_memory() const {
    const char* file = sqlite3_db_filename(db_.get(), "main");
    return file == nullptr || *file == '\0';
}

std::int64_t Database::last_insert_rowid() const { return sqlite3_last_insert_rowid(db_.get()); }

std::int64_t Database::changes() const { return sqlite3_changes64(db_.get()); }

Database::Cached& Database::acquire(const char* sql, const char* operation) {
    auto it = cache_.find(sql);
    if (it == cache_.end()) {
        sqlite3_stmt* st = nullptr;
        const int rc = sqlite3_prepare_v3(db_.get(), sql, -1, SQLITE_PREPARE_PERSISTENT, &st, nullptr);
        if (rc != SQLITE_OK) throw_sqlite_error(db_.get(), operation, rc);
        if (!st) throw Error(operation, std::string("no statement in \"") + sql + "\"");
        it = cache_.emplace(sql, Cached{std::unique_ptr<sqlite3_stmt, Finalize>(st), false}).first;
    }
    if (it->second.in_use) throw std::logic_error(std::string(operation) + ": statement already in use: " + sql);
    it->second.in_use = true;
    return it->second;
}

void Database::exec(const char* script, const std::string& operation) {
    const char* tail = script;
    while (tail && *tail) {
        sqlite3_stmt* raw = nullptr;
        const char* next = nullptr;
        int rc = sqlite3_prepare_v2(db_.get(), tail, -1, &raw, &next);
        if (rc != SQLITE_OK) throw_sqlite_error(db_.get(), operation, rc);
        const std::unique_ptr<sqlite3_stmt, Finalize> st(raw);
        tail = next;
        if (!st) continue;  // only whitespace or a comment was left
        while ((rc = sqlite3_step(st.get())) == SQLITE_ROW) {
        }
        if (rc != SQLITE_DONE) throw_sqlite_error(db_.get(), operation, rc);
    }
}

}  // namespace fulcrum::db
