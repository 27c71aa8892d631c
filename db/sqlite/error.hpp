#pragma once
// fulcrum::db::Error — how every failure of the run store's database layer is reported.
//
// It owns the message format and nothing else:
//   from SQLite   "<operation>: <sqlite3_errmsg> (<extended result code>)"
//                 e.g. "append samples: UNIQUE constraint failed: samples.run_id, samples.first_index (1555)"
//   found by us   "<operation>: <message>"  (code() == 0), e.g. a file locked by another
//                 process, a schema newer than this build, a corrupt chunk
// <operation> is what the caller was doing, in words ("create run", "migrate ./data/fulcrum.db"),
// so a log line says what was lost without a stack trace.
#include <stdexcept>
#include <string>

struct sqlite3;

namespace fulcrum::db {

// Throws the Error for result code `rc` on connection `db` (below).
[[noreturn]] void throw_sqlite_error(sqlite3* db, const std::string& operation, int rc);

class Error : public std::runtime_error {
public:
    // SQLite reported `code` (an extended result code, see sqlite.org/rescode.html) and
    // `message` while doing `operation`.
    Error(const std::string& operation, const std::string& message, int code);
    // A failure found by Fulcrum's own code: code() is 0.
    Error(const std::string& operation, const std::string& message);
    // A write refused by Fulcrum's own space check (the disk reserve, a read-only store):
    // full() is true (code() is SQLITE_FULL) and the message has no code, as it is ours.
    static Error disk_full(const std::string& operation, const std::string& message);

    const std::string& operation() const noexcept { return operation_; }
    // The SQLite extended result code, 0 when the error is not SQLite's.
    int code() const noexcept { return code_; }
    // SQLITE_BUSY or SQLITE_LOCKED (any extended form): another connection holds the file;
    // the same call may succeed later. Everything else (SQLITE_FULL, I/O errors, ...) is not
    // expected to pass by itself.
    bool transient() const noexcept;
    // SQLITE_FULL: the disk, or the cap set by PRAGMA max_page_count, is full; also an I/O
    // error whose system error was ENOSPC (growing the WAL index, say).
    bool full() const noexcept;

private:
    struct Ours {};
    Error(Ours, const std::string& operation, const std::string& message, int code);

    friend void throw_sqlite_error(sqlite3* db, const std::string& operation, int rc);

    std::string operation_;
    int code_ = 0;
    bool no_space_ = false;  // an I/O error from ENOSPC
};

// Throws the Error for result code `rc` on connection `db`: its message is
// sqlite3_errmsg(db), or sqlite3_errstr(rc) when there is no connection.
[[noreturn]] void throw_sqlite_error(sqlite3* db, const std::string& operation, int rc);

}  // namespace fulcrum::db
