#include "db/sqlite/migrate.hpp"

#include <string>

#include "db/sqlite/error.hpp"
#include "db/sqlite/statement.hpp"
#include "db/sqlite/transaction.hpp"

namespace fulcrum::db {

int user_version(Database& db) {
    Statement st(db, "PRAGMA user_version", "read user_version");
    return st.step() ? static_cast<int>(st.int64(0)) : 0;
}

int migrate(Database& db, const char* const migrations[], int count) {
    // The version is read inside the write transaction: two processes opening an old file at
    // once cannot both run the same migration.
    Transaction tx(db, "migrate");
    const int found = user_version(db);
    if (found > count)
        throw Error("migrate " + db.path(), "schema version " + std::to_string(found) +
                                                " is newer than this build's " + std::to_string(count));
    if (found == count) {
        tx.commit();
        return found;
    }
    for (int v = found; v < count; ++v)
        db.exec(migrations[v], "migrate " + db.path() + " to version " + std::to_string(v + 1));
    // PRAGMA takes no bound parameters; the value is the caller's constant, not input.
    db.exec(("PRAGMA user_version=" + std::to_string(count)).c_str(), "set user_version");
    tx.commit();
    return found;
}

}  // namespace fulcrum::db
