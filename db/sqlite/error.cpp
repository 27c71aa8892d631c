#include "db/sqlite/error.hpp"

#include <sqlite3.h>

#include <cerrno>

namespace fulcrum::db {

Error::Error(const std::string& operation, const std::string& message, int code)
    : std::runtime_error(operation + ": " + message + " (" + std::to_string(code) + ")"),
      operation_(operation),
      code_(code) {}

Error::Error(const std::string& operation, const std::string& message)
    : std::runtime_error(operation + ": " + message), operation_(operation) {}

Error::Error(Ours, const std::string& operation, const std::string& message, int code)
    : std::runtime_error(operation + ": " + message), operation_(operation), code_(code) {}

Error Error::disk_full(const std::string& operation, const std::string& message) {
    return Error(Ours{}, operation, message, SQLITE_FULL);
}

bool Error::transient() const noexcept {
    const int primary = code_ & 0xff;
    return primary == SQLITE_BUSY || primary == SQLITE_LOCKED;
}

bool Error::full() const noexcept { return no_space_ || (code_ & 0xff) == SQLITE_FULL; }

void throw_sqlite_error(sqlite3* db, const std::string& operation, int rc) {
    // sqlite3_errmsg describes the connection's most recent failure, which is `rc` when the
    // caller throws right after the call that returned it (every caller here does).
    Error e(operation, db ? sqlite3_errmsg(db) : sqlite3_errstr(rc), rc);
    e.no_space_ = db && (rc & 0xff) == SQLITE_IOERR && sqlite3_system_errno(db) == ENOSPC;
    throw e;
}

}  // namespace fulcrum::db
