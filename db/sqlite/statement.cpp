#include "db/sqlite/statement.hpp"

#include <sqlite3.h>

#include "db/sqlite/error.hpp"

namespace fulcrum::db {

Statement::Statement(Database& db, const char* sql, const char* operation)
    : db_(db), cached_(db.acquire(sql, operation)), st_(cached_.stmt.get()), operation_(operation) {}

Statement::~Statement() {
    // sqlite3_reset returns the error of the last step again; that error was thrown (or the
    // caller stopped early on purpose), so there is nothing more to report here.
    sqlite3_reset(st_);
    sqlite3_clear_bindings(st_);
    cached_.in_use = false;
}

Statement& Statement::check(int rc) {
    if (rc != SQLITE_OK) throw_sqlite_error(db_.handle(), operation_, rc);
    return *this;
}

Statement& Statement::bind(int i, std::int64_t value) { return check(sqlite3_bind_int64(st_, i, value)); }

Statement& Statement::bind(int i, const std::string& value) {
    return check(sqlite3_bind_text64(st_, i, value.data(), value.size(), SQLITE_TRANSIENT, SQLITE_UTF8));
}

Statement& Statement::bind_null(int i) { return check(sqlite3_bind_null(st_, i)); }

Statement& Statement::bind_json_or_null(int i, const nlohmann::json& value) {
    if (value.is_null()) return bind_null(i);
    return bind(i, value.dump());
}

Statement& Statement::bind_blob(int i, const void* data, std::size_t bytes) {
    // sqlite3_bind_blob64 with a null pointer binds NULL, not an empty BLOB.
    if (bytes == 0) return check(sqlite3_bind_zeroblob(st_, i, 0));
    return check(sqlite3_bind_blob64(st_, i, data, bytes, SQLITE_STATIC));
}

bool Statement::step() {
    const int rc = sqlite3_step(st_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    throw_sqlite_error(db_.handle(), operation_, rc);
}

void Statement::run() {
    while (step()) {
    }
}

bool Statement::is_null(int c) const { return sqlite3_column_type(st_, c) == SQLITE_NULL; }

std::int64_t Statement::int64(int c) const { return sqlite3_column_int64(st_, c); }

std::string Statement::text(int c) const {
    const auto* p = reinterpret_cast<const char*>(sqlite3_column_text(st_, c));
    return p ? std::string(p, static_cast<std::size_t>(sqlite3_column_bytes(st_, c))) : std::string();
}

std::optional<std::string> Statement::text_or_null(int c) const {
    if (is_null(c)) return std::nullopt;
    return text(c);
}

nlohmann::json Statement::json_or_null(int c) const {
    if (is_null(c)) return nlohmann::json();
    auto j = nlohmann::json::parse(text(c), nullptr, false);
    if (j.is_discarded()) {
        const char* name = sqlite3_column_name(st_, c);
        throw Error(operation_, std::string("stored JSON in column ") + (name ? name : std::to_string(c)) +
                                    " does not parse");
    }
    return j;
}

const void* Statement::blob(int c) const { return sqlite3_column_blob(st_, c); }

std::size_t Statement::bytes(int c) const { return static_cast<std::size_t>(sqlite3_column_bytes(st_, c)); }

}  // namespace fulcrum::db
