#pragma once
// fulcrum::db::migrate — a file's schema version, kept in PRAGMA user_version, brought up to
// this build's.
//
// migrations[v] is the fixed script that takes version v to v + 1, so a build knows
// `count` versions and migrations[0] creates the schema of an empty file (user_version 0).
// Shipped migrations are never edited; a new version appends one.
//
// migrate() runs, in one Transaction, migrations[found] .. migrations[count - 1] and then
// sets user_version = count: a migration that fails leaves the file exactly as it was. A file
// whose version is above `count` was written by a newer build and is refused (Error, nothing
// changed), since this build cannot know what its columns mean.
#include "db/sqlite/database.hpp"

namespace fulcrum::db {

// PRAGMA user_version of the open file.
int user_version(Database& db);

// Returns the version found before migrating (== count when there was nothing to do).
// Throws Error("migrate <path>", "schema version <v> is newer than this build's <count>"),
// or the failing migration's Error.
int migrate(Database& db, const char* const migrations[], int count);

}  // namespace fulcrum::db
