#pragma once
// fulcrum::db::Transaction — one write transaction on a Database, RAII:
//
//   Transaction tx(db, "append samples");   // BEGIN IMMEDIATE
//   ... statements ...                       // a throw here rolls everything back
//   tx.commit();                             // COMMIT
//
// BEGIN IMMEDIATE takes the write lock at once (waiting up to the busy timeout), so a
// transaction that reads before it writes cannot fail half-way with SQLITE_BUSY when
// another connection writes in between. The destructor rolls back unless commit() succeeded;
// a failed commit() throws and is rolled back too. Transactions do not nest (BEGIN inside
// one is an Error).
#include <string>

#include "db/sqlite/database.hpp"

namespace fulcrum::db {

class Transaction {
public:
    // `operation` names the work in errors; it must outlive the transaction (a literal).
    Transaction(Database& db, const char* operation);
    ~Transaction();
    Transaction(const Transaction&) = delete;
    Transaction& operator=(const Transaction&) = delete;

    void commit();
    bool committed() const { return committed_; }

private:
    Database& db_;
    const char* operation_;
    bool committed_ = false;
};

}  // namespace fulcrum::db
