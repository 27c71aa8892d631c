// db/sqlite/: Database, Statement, Transaction, Error, migrate. Checked against SQLite's own
// view through the C API (pragmas, sqlite3_stmt_busy, sqlite3_get_autocommit) and its
// documented result codes (sqlite.org/rescode.html).
#include <catch2/catch.hpp>
#include <sqlite3.h>

#include <cstring>
#include <stdexcept>
#include <string>

#include "db/sqlite/database.hpp"
#include "db/sqlite/error.hpp"
#include "db/sqlite/migrate.hpp"
#include "db/sqlite/statement.hpp"
#include "db/sqlite/transaction.hpp"
#include "db_test_support.hpp"

using fulcrum::db::Database;
using fulcrum::db::DatabaseSettings;
using fulcrum::db::Error;
using fulcrum::db::Statement;
using fulcrum::db::Synchronous;
using fulcrum::db::Transaction;
using fulcrum::db::test::Raw;
using fulcrum::db::test::TempDir;
using nlohmann::json;

namespace {

std::int64_t scalar(Database& db, const char* sql) {
    Statement st(db, sql, "test query");
    REQUIRE(st.step());
    return st.int64(0);
}

std::string scalar_text(Database& db, const char* sql) {
    Statement st(db, sql, "test query");
    REQUIRE(st.step());
    return st.text(0);
}

// The message and code of the Error that `fn` throws (FAILs when it throws none).
template <class Fn>
Error error_of(Fn&& fn) {
    try {
        fn();
    } catch (const Error& e) {
        return e;
    }
    FAIL("no db::Error was thrown");
    return Error("", "");
}

// Prepared statements alive on the connection, counted by SQLite.
int live_statements(Database& db) {
    int n = 0;
    for (sqlite3_stmt* st = sqlite3_next_stmt(db.handle(), nullptr); st; st = sqlite3_next_stmt(db.handle(), st)) ++n;
    return n;
}

}  // namespace

TEST_CASE("sqlite: a file database opens in WAL mode with foreign keys, synchronous NORMAL and a 5 s busy timeout",
          "[db][sqlite]") {
    TempDir dir;
    Database db(dir.file());
    CHECK(db.path() == dir.file());
    CHECK_FALSE(db.in_memory());
    CHECK(scalar_text(db, "PRAGMA journal_mode") == "wal");
    CHECK(scalar(db, "PRAGMA foreign_keys") == 1);
    CHECK(scalar(db, "PRAGMA synchronous") == 1);  // 0 OFF, 1 NORMAL, 2 FULL
    CHECK(scalar(db, "PRAGMA busy_timeout") == 5000);
    // Another connection sees the file in WAL mode too (it is a property of the file).
    Raw raw(dir.file());
    CHECK(raw.text("PRAGMA journal_mode") == "wal");
}

TEST_CASE("sqlite: settings and open flags are applied", "[db][sqlite]") {
    TempDir dir;
    DatabaseSettings s;
    s.busy_timeout_ms = 250;
    s.foreign_keys = false;
    s.synchronous = Synchronous::full;
    s.wal = false;
    {
        Database db(dir.file(), Database::default_open_flags(), s);
        CHECK(scalar(db, "PRAGMA busy_timeout") == 250);
        CHECK(scalar(db, "PRAGMA foreign_keys") == 0);
        CHECK(scalar(db, "PRAGMA synchronous") == 2);
        CHECK(scalar_text(db, "PRAGMA journal_mode") == "delete");  // SQLite's default, left alone
        db.exec("CREATE TABLE t(x); INSERT INTO t VALUES(1);", "create");
    }
    // Read-only: opening works, writing is refused by SQLite (SQLITE_READONLY, 8).
    Database ro(dir.file(), SQLITE_OPEN_READONLY, s);
    CHECK(scalar(ro, "SELECT COUNT(*) FROM t") == 1);
    const Error e = error_of([&] { Statement(ro, "INSERT INTO t VALUES(2)", "add x").run(); });
    CHECK(e.code() == SQLITE_READONLY);
    CHECK(std::string(e.what()) == "add x: attempt to write a readonly database (8)");

    Database mem(":memory:");
    CHECK(mem.in_memory());
    CHECK(scalar_text(mem, "PRAGMA journal_mode") == "memory");  // WAL is not for memory; not an error
}

TEST_CASE("sqlite: a file that cannot be opened is an Error naming the path", "[db][sqlite]") {
    const Error e = error_of([] { Database db("/nonexistent-fulcrum-dir/x.db"); });
    CHECK(e.operation() == "open /nonexistent-fulcrum-dir/x.db");
    CHECK((e.code() & 0xff) == SQLITE_CANTOPEN);  // 14
    CHECK(std::string(e.what()) ==
          "open /nonexistent-fulcrum-dir/x.db: unable to open database file (" + std::to_string(e.code()) + ")");
}

TEST_CASE("sqlite: Error text is <operation>: <sqlite message> (<code>)", "[db][sqlite]") {
    Database db(":memory:");
    db.exec("CREATE TABLE t(id INTEGER PRIMARY KEY, v TEXT NOT NULL);", "create t");

    Error e = error_of([&] { Statement(db, "SELECT * FROM missing", "list things"); });
    CHECK(std::string(e.what()) == "list things: no such table: missing (1)");  // SQLITE_ERROR
    CHECK(e.operation() == "list things");
    CHECK(e.code() == SQLITE_ERROR);

    Statement(db, "INSERT INTO t VALUES(1, 'a')", "add thing").run();
    e = error_of([&] { Statement(db, "INSERT INTO t VALUES(1, 'b')", "add thing").run(); });
    // Extended result codes are on: SQLITE_CONSTRAINT_PRIMARYKEY, not plain SQLITE_CONSTRAINT (19).
    CHECK(SQLITE_CONSTRAINT_PRIMARYKEY == 1555);
    CHECK(e.code() == 1555);
    CHECK(std::string(e.what()) == "add thing: UNIQUE constraint failed: t.id (1555)");

    e = error_of([&] { Statement(db, "INSERT INTO t VALUES(2, NULL)", "add null").run(); });
    CHECK(std::string(e.what()) == "add null: NOT NULL constraint failed: t.v (1299)");  // _CONSTRAINT_NOTNULL

    e = error_of([&] { Statement(db, "SELECT v FROM t WHERE id=?1", "bind past the end").bind(2, std::int64_t{1}); });
    CHECK(std::string(e.what()) == "bind past the end: column index out of range (25)");  // SQLITE_RANGE

    e = error_of([&] { db.exec("CREATE TABLE t(x);", "create t again"); });
    CHECK(std::string(e.what()) == "create t again: table t already exists (1)");

    // Found by Fulcrum, not SQLite: no code.
    const Error own("read samples", "corrupt chunk at row 5 of run 3");
    CHECK(std::string(own.what()) == "read samples: corrupt chunk at row 5 of run 3");
    CHECK(own.code() == 0);
}

TEST_CASE("sqlite: a Statement guard resets its statement and clears its bindings on scope exit", "[db][sqlite]") {
    Database db(":memory:");
    db.exec("CREATE TABLE t(id INTEGER PRIMARY KEY, v TEXT); "
            "INSERT INTO t VALUES(1, 'one'), (2, 'two'), (3, 'three');",
            "fill t");
    const char* sql = "SELECT v FROM t WHERE id>=?1 ORDER BY id";
    const std::size_t setup = db.cached_statements();  // the connection setup's own (PRAGMA journal_mode)
    CHECK(live_statements(db) == static_cast<int>(setup));
    sqlite3_stmt* handle = nullptr;
    {
        Statement st(db, sql, "read t");
        st.bind(1, std::int64_t{2});
        REQUIRE(st.step());
        CHECK(st.text(0) == "two");
        handle = st.handle();
        CHECK(sqlite3_stmt_busy(handle));  // mid-SELECT: holding a read transaction
    }
    CHECK_FALSE(sqlite3_stmt_busy(handle));  // reset by the guard
    {
        Statement st(db, sql, "read t");
        CHECK(st.handle() == handle);  // the cached statement, not a new one
        CHECK_FALSE(st.step());        // ?1 is NULL again: id >= NULL matches nothing
    }
    {
        Statement st(db, sql, "read t");
        st.bind(1, std::int64_t{1});
        REQUIRE(st.step());
        CHECK(st.text(0) == "one");  // from the first row again
    }
    CHECK(db.cached_statements() == setup + 1);
    CHECK(live_statements(db) == static_cast<int>(setup + 1));
    {
        Statement st(db, "SELECT COUNT(*) FROM t", "count t");
        CHECK(db.cached_statements() == setup + 2);
        // The same text while a guard holds it would reset it under that guard.
        CHECK_THROWS_AS(Statement(db, "SELECT COUNT(*) FROM t", "count t again"), std::logic_error);
    }
    Statement again(db, "SELECT COUNT(*) FROM t", "count t");  // free again
    REQUIRE(again.step());
    CHECK(again.int64(0) == 3);
    CHECK(live_statements(db) == static_cast<int>(setup + 2));
}

TEST_CASE("sqlite: Statement binds and reads text, NULL, JSON and BLOBs", "[db][sqlite]") {
    Database db(":memory:");
    db.exec("CREATE TABLE t(id INTEGER PRIMARY KEY, s TEXT, j TEXT, b BLOB);", "create t");
    const unsigned char bytes[] = {0, 1, 2, 0xff};
    {
        Statement st(db, "INSERT INTO t VALUES(?1, ?2, ?3, ?4)", "add");
        st.bind(1, std::int64_t{1}).bind(2, std::string("a\0b", 3)).bind_json_or_null(3, json{{"k", {1, 2}}});
        st.bind_blob(4, bytes, sizeof bytes);
        st.run();
    }
    CHECK(db.changes() == 1);
    CHECK(db.last_insert_rowid() == 1);
    {
        Statement st(db, "INSERT INTO t VALUES(?1, ?2, ?3, ?4)", "add");
        st.bind(1, std::int64_t{2}).bind_null(2).bind_json_or_null(3, nullptr).bind_blob(4, nullptr, 0);
        st.run();
    }
    {
        Statement st(db, "SELECT s, j, b, typeof(j), typeof(b), length(b) FROM t ORDER BY id", "read");
        REQUIRE(st.step());
        CHECK(st.text(0) == std::string("a\0b", 3));  // embedded NUL kept: lengths, not C strings
        CHECK(st.text_or_null(0) == std::string("a\0b", 3));
        CHECK(st.json_or_null(1) == json{{"k", {1, 2}}});
        REQUIRE(st.bytes(2) == 4);
        CHECK(std::memcmp(st.blob(2), bytes, 4) == 0);
        REQUIRE(st.step());
        CHECK(st.is_null(0));
        CHECK(st.text(0).empty());
        CHECK_FALSE(st.text_or_null(0));
        CHECK(st.json_or_null(1).is_null());
        CHECK(st.text(3) == "null");   // a JSON null is SQL NULL
        CHECK(st.text(4) == "blob");   // zero bytes: an empty BLOB, not NULL
        CHECK(st.int64(5) == 0);
        CHECK_FALSE(st.step());
    }
    db.exec("UPDATE t SET j='{not json' WHERE id=1;", "spoil j");
    Statement st(db, "SELECT j FROM t WHERE id=1", "read j");
    REQUIRE(st.step());
    const Error e = error_of([&] { (void)st.json_or_null(0); });
    CHECK(std::string(e.what()) == "read j: stored JSON in column j does not parse");
}

TEST_CASE("sqlite: a Transaction commits, and rolls back when an exception leaves its scope", "[db][sqlite]") {
    TempDir dir;
    Database db(dir.file());
    db.exec("CREATE TABLE t(id INTEGER PRIMARY KEY);", "create t");
    auto rows = [&] { return scalar(db, "SELECT COUNT(*) FROM t"); };
    auto insert = [&](std::int64_t id) { Statement(db, "INSERT INTO t VALUES(?1)", "add row").bind(1, id).run(); };
    {
        Transaction tx(db, "add one");
        insert(1);
        CHECK_FALSE(tx.committed());
        tx.commit();
        CHECK(tx.committed());
    }
    CHECK(rows() == 1);

    // A C++ exception thrown between statements.
    try {
        Transaction tx(db, "add two");
        insert(2);
        insert(3);
        CHECK(rows() == 3);  // visible inside the transaction
        throw std::runtime_error("the caller failed half-way");
    } catch (const std::runtime_error& e) {
        CHECK(std::string(e.what()) == "the caller failed half-way");
    }
    CHECK(rows() == 1);
    CHECK(sqlite3_get_autocommit(db.handle()) == 1);  // no transaction left open

    // An SQL error in the second statement takes the first one back too.
    const Error e = error_of([&] {
        Transaction tx(db, "add dup");
        insert(4);
        insert(1);  // primary key taken
        tx.commit();
    });
    CHECK(e.code() == SQLITE_CONSTRAINT_PRIMARYKEY);
    CHECK(rows() == 1);
    CHECK(sqlite3_get_autocommit(db.handle()) == 1);

    // Leaving the scope without commit() is a rollback as well.
    {
        Transaction tx(db, "forgotten");
        insert(5);
    }
    CHECK(rows() == 1);

    // Transactions do not nest.
    {
        Transaction tx(db, "outer");
        const Error nested = error_of([&] { Transaction inner(db, "inner"); });
        CHECK(std::string(nested.what()) == "inner: cannot start a transaction within a transaction (1)");
        insert(6);
        tx.commit();
    }
    CHECK(rows() == 2);
}

TEST_CASE("sqlite: a Transaction takes the write lock at BEGIN (IMMEDIATE)", "[db][sqlite]") {
    TempDir dir;
    Database a(dir.file());
    a.exec("CREATE TABLE t(id INTEGER PRIMARY KEY);", "create t");
    DatabaseSettings no_wait;
    no_wait.busy_timeout_ms = 0;
    Database b(dir.file(), Database::default_open_flags(), no_wait);
    {
        Transaction tx(a, "hold the lock");
        // A deferred BEGIN would succeed here and fail only at b's first write.
        const Error e = error_of([&] { Transaction other(b, "second writer"); });
        CHECK(e.code() == SQLITE_BUSY);  // 5
        CHECK(std::string(e.what()) == "second writer: database is locked (5)");
        tx.commit();
    }
    Transaction now(b, "second writer");  // free once a committed
    now.commit();
}

TEST_CASE("sqlite: migrate runs the missing migrations in one transaction and refuses a newer file",
          "[db][sqlite]") {
    const char* const migrations[] = {
        "CREATE TABLE a(x);",
        "CREATE TABLE b(y); INSERT INTO a VALUES(1);",
        "ALTER TABLE a ADD COLUMN z TEXT;",
    };
    TempDir dir;
    Database db(dir.file());
    CHECK(fulcrum::db::user_version(db) == 0);
    CHECK(fulcrum::db::migrate(db, migrations, 2) == 0);
    CHECK(fulcrum::db::user_version(db) == 2);
    CHECK(scalar(db, "SELECT COUNT(*) FROM sqlite_master WHERE type='table' AND name IN ('a','b')") == 2);
    CHECK(scalar(db, "SELECT COUNT(*) FROM a") == 1);

    CHECK(fulcrum::db::migrate(db, migrations, 2) == 2);  // nothing to do, nothing run twice
    CHECK(scalar(db, "SELECT COUNT(*) FROM a") == 1);

    CHECK(fulcrum::db::migrate(db, migrations, 3) == 2);  // only the appended one
    CHECK(scalar(db, "SELECT COUNT(*) FROM pragma_table_info('a') WHERE name='z'") == 1);
    CHECK(scalar(db, "SELECT COUNT(*) FROM a") == 1);

    const Error e = error_of([&] { fulcrum::db::migrate(db, migrations, 1); });
    CHECK(std::string(e.what()) == "migrate " + dir.file() + ": schema version 3 is newer than this build's 1");
    CHECK(fulcrum::db::user_version(db) == 3);
    CHECK(sqlite3_get_autocommit(db.handle()) == 1);
    Raw raw(dir.file());
    CHECK(raw.integer("PRAGMA user_version") == 3);
}

TEST_CASE("sqlite: a migration that fails leaves the file as it was", "[db][sqlite]") {
    const char* const migrations[] = {
        "CREATE TABLE a(x); INSERT INTO a VALUES(1);",
        "CREATE TABLE b(y); CREATE TABLE a(x);",  // a exists: fails after b was made
    };
    TempDir dir;
    Database db(dir.file());
    const Error e = error_of([&] { fulcrum::db::migrate(db, migrations, 2); });
    CHECK(std::string(e.what()) == "migrate " + dir.file() + " to version 2: table a already exists (1)");
    CHECK(fulcrum::db::user_version(db) == 0);
    CHECK(scalar(db, "SELECT COUNT(*) FROM sqlite_master") == 0);  // neither a nor b
    CHECK(sqlite3_get_autocommit(db.handle()) == 1);
    CHECK(fulcrum::db::migrate(db, migrations, 1) == 0);  // the good prefix still applies
    CHECK(fulcrum::db::user_version(db) == 1);
}
