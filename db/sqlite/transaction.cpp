#include "db/sqlite/transaction.hpp"

#include <sqlite3.h>

#include "core/log/logger.hpp"
#include "db/sqlite/statement.hpp"

namespace fulcrum::db {

Transaction::Transaction(Database& db, const char* operation) : db_(db), operation_(operation) {
    Statement(db_, "BEGIN IMMEDIATE", operation_).run();
}

Transaction::~Transaction() {
    if (committed_) return;
    // After some errors (SQLITE_FULL, SQLITE_IOERR, SQLITE_NOMEM, ...) SQLite has already
    // rolled the transaction back itself: the connection is in autocommit mode again and a
    // ROLLBACK would fail with "no transaction is active".
    if (sqlite3_get_autocommit(db_.handle())) return;
    // Not a cached Statement: preparing one may throw, and a destructor must not.
    const int rc = sqlite3_exec(db_.handle(), "ROLLBACK", nullptr, nullptr, nullptr);
    if (rc != SQLITE_OK)
        log::error("db", std::string(operation_) + ": ROLLBACK failed: " + sqlite3_errmsg(db_.handle()) + " (" +
                             std::to_string(rc) + "); the connection may still hold the transaction");
}

void Transaction::commit() {
    Statement(db_, "COMMIT", operation_).run();
    committed_ = true;
}

}  // namespace fulcrum::db
