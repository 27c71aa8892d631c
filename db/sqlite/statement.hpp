#pragma once
// fulcrum::db::Statement — the guard through which a cached statement of a Database is used.
//
//   Statement st(db, "SELECT name FROM runs WHERE id=?1", "get run");
//   st.bind(1, id);
//   while (st.step()) names.push_back(st.text(0));
//
// It owns one use of the statement: the constructor takes it from the connection's cache
// (compiling it the first time), the destructor resets it and clears its bindings, so the
// next use starts clean and a half-read SELECT does not keep its read transaction open
// (which would hold WAL checkpoints back). One guard per SQL text at a time: a second guard
// on the same text while the first lives is a std::logic_error.
//
// Values are always bound (?1, ?2, ... numbered from 1), never spliced into the SQL text.
// Columns are numbered from 0 and read from the current row (after step() returned true).
// Failures throw db::Error naming the guard's operation.
#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "db/sqlite/database.hpp"

namespace fulcrum::db {

class Statement {
public:
    // `operation` names what the caller is doing in errors; it must outlive the guard (a
    // string literal).
    Statement(Database& db, const char* sql, const char* operation);
    ~Statement();
    Statement(const Statement&) = delete;
    Statement& operator=(const Statement&) = delete;

    Statement& bind(int i, std::int64_t value);
    Statement& bind(int i, const std::string& value);  // copied by SQLite
    Statement& bind_null(int i);
    // SQL NULL for a JSON null, else the value's text (dump()).
    Statement& bind_json_or_null(int i, const nlohmann::json& value);
    // Not copied: `data` must stay valid while the guard lives. Zero bytes bind an empty
    // BLOB (not NULL).
    Statement& bind_blob(int i, const void* data, std::size_t bytes);

    // True: a row is ready; false: the statement is done.
    bool step();
    // Steps to the end (an INSERT, UPDATE, DELETE, or rows nobody needs).
    void run();

    bool is_null(int c) const;
    std::int64_t int64(int c) const;
    std::string text(int c) const;  // "" for NULL
    std::optional<std::string> text_or_null(int c) const;
    // Parsed JSON text; null for SQL NULL. Error when the stored text does not parse.
    nlohmann::json json_or_null(int c) const;
    // The BLOB's bytes (valid until the next step or the guard's end) and their count.
    const void* blob(int c) const;
    std::size_t bytes(int c) const;

    sqlite3_stmt* handle() const { return st_; }

private:
    Statement& check(int rc);

    Database& db_;
    Database::Cached& cached_;
    sqlite3_stmt* st_;
    const char* operation_;
};

}  // namespace fulcrum::db
