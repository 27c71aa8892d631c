#include "db/run_store.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <stdexcept>

#include "core/log/logger.hpp"

#include "db/sample_blob.hpp"
#include "db/sqlite/migrate.hpp"
#include "db/sqlite/statement.hpp"
#include "db/sqlite/transaction.hpp"

namespace fulcrum::db {

namespace {

// Migration i takes user_version i to i + 1. Never edit a shipped migration; append one.
const char* const kMigrations[] = {
    // 0 -> 1
    R"sql(
CREATE TABLE runs(
  id           INTEGER PRIMARY KEY AUTOINCREMENT,
  created      TEXT NOT NULL,
  name         TEXT NOT NULL DEFAULT '',
  status       TEXT NOT NULL CHECK(status IN ('queued','running','completed',
                                              'stopped','failed','interrupted')),
  plant        TEXT NOT NULL,
  spec         TEXT NOT NULL,
  columns      TEXT NOT NULL,
  K            TEXT,
  timing       TEXT,
  metrics      TEXT,
  error        TEXT NOT NULL DEFAULT '',
  sample_count INTEGER NOT NULL DEFAULT 0,
  started      TEXT,
  finished     TEXT);
CREATE INDEX runs_by_plant  ON runs(plant, id);
CREATE INDEX runs_by_status ON runs(status, id);
CREATE TABLE samples(
  run_id      INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,
  first_index INTEGER NOT NULL,
  row_count   INTEGER NOT NULL,
  cols        INTEGER NOT NULL,
  data        BLOB NOT NULL,
  PRIMARY KEY(run_id, first_index));
)sql",
    // 1 -> 2: the column meta (name, unit, role) of a run's samples. v1 runs keep NULL: their
    // names are in `columns`, their units were never stored.
    R"sql(
ALTER TABLE runs ADD COLUMN layout TEXT;
)sql",
    // 2 -> 3: a deleted run is hidden at once (deleting = 1) and its samples are removed in
    // bounded steps afterwards (purge_step), so a delete never holds the file for long.
    R"sql(
ALTER TABLE runs ADD COLUMN deleting INTEGER NOT NULL DEFAULT 0;
)sql",
    // 3 -> 4: identifications (fulcrum identify / POST /api/identify): the spec, the result,
    // and the stored runs each used (db/identification_rows.cpp). A run's row may be deleted
    // later; the link stays, naming the run the result came from.
    R"sql(
CREATE TABLE identifications(
  id       INTEGER PRIMARY KEY AUTOINCREMENT,
  created  TEXT NOT NULL,
  name     TEXT NOT NULL DEFAULT '',
  status   TEXT NOT NULL CHECK(status IN ('running','completed','cancelled','failed','interrupted')),
  plant    TEXT NOT NULL,
  spec     TEXT NOT NULL,
  result   TEXT,
  error    TEXT NOT NULL DEFAULT '',
  finished TEXT);
CREATE TABLE identification_runs(
  identification_id INTEGER NOT NULL REFERENCES identifications(id) ON DELETE CASCADE,
  run_id            INTEGER NOT NULL,
  role              TEXT NOT NULL CHECK(role IN ('estimation','validation')),
  PRIMARY KEY(identification_id, role, run_id));
CREATE INDEX identification_runs_by_run ON identification_runs(run_id);
)sql",
    // 4 -> 5: a physical rig's fault latch and counts (db/rig_latch_rows.cpp), so that a rig
    // that tripped is still latched after a restart. Keyed by the server's rig id; driver and
    // address are what the id was made of: a later id scheme re-keys these rows from them
    // (one UPDATE in a new migration), it never drops them.
    R"sql(
CREATE TABLE rig_latches(
  rig_id     TEXT PRIMARY KEY,
  driver     TEXT NOT NULL,
  address    TEXT NOT NULL,
  state      TEXT NOT NULL CHECK(state IN ('idle','running','fault')),
  fault      TEXT NOT NULL DEFAULT '',
  fault_at   TEXT,
  run_id     INTEGER,
  faults     INTEGER NOT NULL DEFAULT 0,
  runs       INTEGER NOT NULL DEFAULT 0,
  updated_at TEXT NOT NULL);
)sql",
};
constexpr int kMigrationCount = static_cast<int>(sizeof kMigrations / sizeof kMigrations[0]);
static_assert(kMigrationCount == RunStore::kSchemaVersion, "one migration per schema version");

#define FULCRUM_NOW "strftime('%Y-%m-%dT%H:%M:%fZ','now')"

const char* const kRunColumns =
    "id, created, name, status, plant, spec, columns, K, timing, metrics, error, "
    "sample_count, started, finished, layout";

std::vector<std::string> parse_columns(const std::string& text) {
    const auto j = nlohmann::json::parse(text, nullptr, false);
    if (!j.is_array()) throw Error("read run", "columns is not a JSON array");
    std::vector<std::string> cols;
    for (const auto& c : j) {
        if (!c.is_string()) throw Error("read run", "columns holds a non-string");
        cols.push_back(c.get<std::string>());
    }
    return cols;
}

// The column names of a layout given to create_run, checking its shape.
std::vector<std::string> layout_names(const nlohmann::json& layout) {
    if (!layout.is_array())
        throw std::invalid_argument(std::string("create_run: layout must be a JSON array of column objects "
                                                "{\"name\", \"unit\", \"role\"}, not ") +
                                    layout.type_name());
    if (layout.empty()) throw std::invalid_argument("create_run: layout is empty (a run has at least one column)");
    std::vector<std::string> names;
    for (std::size_t i = 0; i < layout.size(); ++i) {
        const auto& c = layout[i];
        const std::string at = "create_run: layout[" + std::to_string(i) + "]";
        if (!c.is_object()) throw std::invalid_argument(at + " must be an object, not " + c.type_name());
        const auto name = c.find("name");
        if (name == c.end()) throw std::invalid_argument(at + " has no \"name\"");
        if (!name->is_string()) throw std::invalid_argument(at + ".name must be a string, not " + name->type_name());
        for (const char* key : {"unit", "role"}) {
            const auto v = c.find(key);
            if (v != c.end() && !v->is_string())
                throw std::invalid_argument(at + "." + key + " must be a string, not " + v->type_name());
        }
        names.push_back(name->get<std::string>());
    }
    return names;
}

RunRow read_row(const Statement& st) {
    RunRow r;
    r.id = st.int64(0);
    r.created = st.text(1);
    r.name = st.text(2);
    r.status = st.text(3);
    r.plant = st.text(4);
    r.spec = st.json_or_null(5);
    r.columns = parse_columns(st.text(6));
    r.K = st.json_or_null(7);
    r.timing = st.json_or_null(8);
    r.metrics = st.json_or_null(9);
    r.error = st.text(10);
    r.sample_count = st.int64(11);
    r.started = st.text_or_null(12);
    r.finished = st.text_or_null(13);
    r.layout = st.json_or_null(14);
    return r;
}

// The lock of an on-disk file, its parent folders made first. In-memory databases take none;
// "file:" URIs take none here because Database refuses them (their file name is not the path).
std::optional<FileLock> lock_for(const std::string& path) {
    if (path.empty() || path == ":memory:" || path.rfind("file:", 0) == 0) return std::nullopt;
    const auto parent = std::filesystem::path(path).parent_path();
    std::error_code ec;
    if (!parent.empty()) std::filesystem::create_directories(parent, ec);
    if (ec) throw Error("open " + path, "cannot create " + parent.string() + ": " + ec.message());
    return std::optional<FileLock>(std::in_place, path);
}

// "3.1 MiB": sizes in the store's messages.
std::string mib_text(std::uint64_t bytes) {
    char b[32];
    std::snprintf(b, sizeof b, "%.1f MiB", static_cast<double>(bytes) / (1024.0 * 1024.0));
    return b;
}

// A file of `bytes` preallocated at `path` (its blocks taken now, not sparse); false with
// `why` when the disk has no room for it (nothing is left behind then).
bool make_ballast_file(const std::string& path, std::uint64_t bytes, std::string& why) {
    const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_CLOEXEC, 0644);
    if (fd < 0) {
        why = std::strerror(errno);
        return false;
    }
    const int rc = posix_fallocate(fd, 0, static_cast<off_t>(bytes));
    if (rc == 0 && ::ftruncate(fd, static_cast<off_t>(bytes)) == 0) {
        ::close(fd);
        return true;
    }
    why = std::strerror(rc ? rc : errno);
    ::close(fd);
    ::unlink(path.c_str());
    return false;
}

}  // namespace

const std::vector<std::string>& statuses() {
    static const std::vector<std::string> s{"queued", "running", "completed", "stopped", "failed", "interrupted"};
    return s;
}

bool is_valid_status(const std::string& status) {
    const auto& s = statuses();
    return std::find(s.begin(), s.end(), status) != s.end();
}

bool is_final_status(const std::string& status) {
    return status == "completed" || status == "stopped" || status == "failed" || status == "interrupted";
}

// Member initializers in order (see the header): lock, then connection. If migrating or
// marking throws, both are unwound by their own destructors.
// A short busy timeout: the store's mutex is held while SQLite waits for another process's
// lock, so a long wait would hold up every reader of the store. A writer told "busy" is
// retried by its caller (the run manager keeps the rows; the API answers 503).
DatabaseSettings store_settings() {
    DatabaseSettings s;
    s.busy_timeout_ms = RunStore::kBusyTimeoutMs;
    return s;
}

RunStore::RunStore(const std::string& path)
    : path_(path), lock_(lock_for(path)), db_(path, Database::default_open_flags(), store_settings()) {
    // Freed pages go back to the file system in steps (reclaim()): auto_vacuum=INCREMENTAL,
    // which a file takes only before its first table, or through one VACUUM (an older file,
    // once).
    auto pragma_int = [this](const char* sql) {
        Statement st(db_, sql, "read pragma");
        return st.step() ? st.int64(0) : 0;
    };
    if (user_version(db_) == 0 && pragma_int("PRAGMA page_count") <= 1)
        db_.exec("PRAGMA auto_vacuum=INCREMENTAL", "set auto_vacuum");
    // A full disk must still take a delete: no zeroing of freed pages (secure_delete writes
    // every freed page to the WAL), and a WAL small enough that its checkpoint fits in the
    // ballast (the default 1000 pages are 64 MiB here).
    db_.exec("PRAGMA secure_delete=OFF", "set secure_delete");
    db_.exec(("PRAGMA wal_autocheckpoint=" + std::to_string(kWalCheckpointPages)).c_str(), "set wal_autocheckpoint");
    db_.exec(("PRAGMA journal_size_limit=" + std::to_string(kWalLimitBytes)).c_str(), "set journal_size_limit");
    migrate(db_, kMigrations, kMigrationCount);
    if (pragma_int("PRAGMA auto_vacuum") != 2 && !db_.in_memory()) {
        db_.exec("PRAGMA auto_vacuum=INCREMENTAL", "set auto_vacuum");
        db_.exec("VACUUM", "vacuum " + path + " to turn on incremental vacuum");
    }
    // A ballast left by an earlier process is held: on a full disk it is what lets the
    // marking below (and a delete) proceed.
    if (on_disk() && ::access(ballast_path().c_str(), F_OK) == 0) ballast_held_ = true;
    try {
        freeing("mark interrupted runs", [this] { mark_interrupted(); });
    } catch (const Error& e) {
        if (!e.full()) throw;
        // The file reads; it cannot be written until space returns (try_writable).
        interrupted_.clear();
        read_only_ = true;
        read_only_reason_ = std::string("the disk holding ") + path_ + " is full (" + e.what() +
                            "): runs left running are not marked interrupted yet";
        log::warn("db", "the store is read-only: " + read_only_reason_ +
                            "; it becomes writable when space is freed on that disk");
    }
}

bool RunStore::on_disk() const { return !(path_.empty() || path_ == ":memory:" || path_.rfind("file:", 0) == 0); }

bool RunStore::release_ballast(const std::string& why) {
    std::lock_guard<std::mutex> lock(space_mutex_);
    if (!ballast_held_) return false;
    ballast_held_ = false;
    if (::unlink(ballast_path().c_str()) != 0 && errno != ENOENT) {
        log::error("db", "the ballast " + ballast_path() + " could not be deleted (" + std::strerror(errno) + "); " +
                             why + " fails");
        return false;
    }
    log::warn("db", "the disk holding " + path_ + " is full: the store's ballast (" + ballast_path() +
                        ") is released so that this can be stored: " + why +
                        "; writes that add data are refused until it is made again");
    return true;
}

void RunStore::set_space(std::uint64_t reserve_bytes, std::uint64_t ballast_bytes) {
    {
        std::lock_guard<std::mutex> lock(space_mutex_);
        reserve_bytes_ = reserve_bytes;
        ballast_bytes_ = ballast_bytes;
        if (ballast_bytes == 0 && ballast_held_ && on_disk()) {
            ::unlink(ballast_path().c_str());
            ballast_held_ = false;
        }
    }
    restore_ballast();
}

bool RunStore::ballast_held() const {
    std::lock_guard<std::mutex> lock(space_mutex_);
    return ballast_held_;
}

bool RunStore::restore_ballast() {
    std::lock_guard<std::mutex> lock(space_mutex_);
    if (!on_disk() || ballast_bytes_ == 0 || ballast_held_) return true;
    const std::uint64_t free_bytes = disk_available_bytes();
    // Made whenever it fits with a page to spare: it is part of the reserve, not on top of it.
    if (free_bytes == UINT64_MAX || free_bytes < ballast_bytes_ + (64u << 10)) return false;
    std::string why;
    if (!make_ballast_file(ballast_path(), ballast_bytes_, why)) {
        log::warn("db", "the store's ballast " + ballast_path() + " could not be made: " + why);
        return false;
    }
    ballast_held_ = true;
    log::info("db", "the store's ballast of " + mib_text(ballast_bytes_) + " is in place (" + ballast_path() +
                        "): a delete can proceed on a full disk");
    return true;
}

void RunStore::check_reserve(std::uint64_t bytes_about_to_write, const std::string& operation) {
    if (!on_disk()) return;
    restore_ballast();
    std::lock_guard<std::mutex> lock(space_mutex_);
    if (read_only_)
        throw Error::disk_full(operation,
                               "the store is read-only: " + read_only_reason_ +
                                   "; free space on that disk (delete other files) and it recovers by itself");
    const std::uint64_t free_bytes = disk_available_bytes();
    if (free_bytes == UINT64_MAX) return;
    // The ballast is part of the reserve: it is there for the same ends and deletes.
    const std::uint64_t kept = free_bytes + (ballast_held_ ? ballast_bytes_ : 0);
    const std::string disk = "the disk holding " + path_ + " has " + mib_text(free_bytes) + " free";
    if (kept < reserve_bytes_)
        throw Error::disk_full(operation, disk + ", below the reserve of " + mib_text(reserve_bytes_) +
                                              " (disk_reserve_bytes); delete runs to free space");
    if (kept - reserve_bytes_ < bytes_about_to_write || free_bytes < bytes_about_to_write)
        throw Error::disk_full(operation, disk + "; writing " + mib_text(bytes_about_to_write) +
                                              " more would leave less than the reserve of " + mib_text(reserve_bytes_) +
                                              " (disk_reserve_bytes); delete runs to free space");
    if (ballast_bytes_ && !ballast_held_)
        throw Error::disk_full(operation,
                               disk + ", not enough to make the store's ballast of " + mib_text(ballast_bytes_) +
                                   " again (the room a delete needs on a full disk); delete runs to free space");
}

bool RunStore::read_only() const {
    std::lock_guard<std::mutex> lock(space_mutex_);
    return read_only_;
}

std::string RunStore::read_only_reason() const {
    std::lock_guard<std::mutex> lock(space_mutex_);
    return read_only_reason_;
}

bool RunStore::try_writable() {
    if (!read_only()) return true;
    try {
        freeing("mark interrupted runs", [this] {
            std::lock_guard<std::mutex> lock(mutex_);
            mark_interrupted();
        });
    } catch (const Error& e) {
        if (!e.full()) throw;
        return false;
    }
    std::lock_guard<std::mutex> lock(space_mutex_);
    read_only_ = false;
    read_only_reason_.clear();
    log::info("db", "the store is writable again (" + mib_text(disk_available_bytes()) + " free on the disk holding " +
                        path_ + "); " + std::to_string(interrupted_.size()) +
                        " runs left running are marked interrupted");
    return true;
}

void RunStore::set_max_bytes(std::uint64_t bytes) {
    std::lock_guard<std::mutex> lock(mutex_);
    Statement ps(db_, "PRAGMA page_size", "read page_size");
    const std::int64_t page = ps.step() ? ps.int64(0) : 65536;
    // 0 asks for SQLite's own maximum; the pragma cannot go below the file's current size.
    const std::int64_t pages =
        bytes ? std::max<std::int64_t>(1, static_cast<std::int64_t>(bytes / page)) : 4294967294LL;
    db_.exec(("PRAGMA max_page_count=" + std::to_string(pages)).c_str(), "set max_page_count");
}

std::uint64_t RunStore::used_bytes() {
    std::lock_guard<std::mutex> lock(mutex_);
    auto value = [this](const char* sql) {
        Statement st(db_, sql, "read file size");
        return st.step() ? st.int64(0) : 0;
    };
    const std::int64_t page = value("PRAGMA page_size");
    return static_cast<std::uint64_t>(
        std::max<std::int64_t>(0, value("PRAGMA page_count") - value("PRAGMA freelist_count")) * page);
}

std::uint64_t RunStore::max_bytes() {
    std::lock_guard<std::mutex> lock(mutex_);
    Statement a(db_, "PRAGMA page_size", "read page_size");
    const std::int64_t page = a.step() ? a.int64(0) : 0;
    Statement b(db_, "PRAGMA max_page_count", "read max_page_count");
    const std::int64_t pages = b.step() ? b.int64(0) : 0;
    return static_cast<std::uint64_t>(page) * static_cast<std::uint64_t>(pages);
}

std::uint64_t RunStore::disk_available_bytes() const {
    if (path_.empty() || path_ == ":memory:" || path_.rfind("file:", 0) == 0) return UINT64_MAX;
    std::error_code ec;
    auto dir = std::filesystem::path(path_).parent_path();
    if (dir.empty()) dir = ".";
    const auto info = std::filesystem::space(dir, ec);
    return ec ? UINT64_MAX : static_cast<std::uint64_t>(info.available);
}

std::vector<std::int64_t> RunStore::unscored_interrupted() {
    std::lock_guard<std::mutex> lock(mutex_);
    Statement st(db_, "SELECT id FROM runs WHERE status='interrupted' AND metrics IS NULL AND deleting=0 ORDER BY id",
                 "list interrupted runs");
    std::vector<std::int64_t> ids;
    while (st.step()) ids.push_back(st.int64(0));
    return ids;
}

bool RunStore::mark_deleting(std::int64_t id) {
    return freeing("delete run " + std::to_string(id), [&] {
        std::lock_guard<std::mutex> lock(mutex_);
        Statement st(db_, "UPDATE runs SET deleting=1 WHERE id=?1 AND deleting=0", "delete run");
        st.bind(1, id);
        st.run();
        return db_.changes() > 0;
    });
}

std::vector<std::int64_t> RunStore::deleting_runs() {
    std::lock_guard<std::mutex> lock(mutex_);
    Statement st(db_, "SELECT id FROM runs WHERE deleting=1 ORDER BY id", "list deleted runs");
    std::vector<std::int64_t> ids;
    while (st.step()) ids.push_back(st.int64(0));
    return ids;
}

std::int64_t RunStore::purge_step(std::int64_t id, std::int64_t max_chunks) {
    return freeing("purge run " + std::to_string(id), [&] {
        std::lock_guard<std::mutex> lock(mutex_);
        Transaction tx(db_, "purge run");
        Statement st(db_,
                     "DELETE FROM samples WHERE run_id=?1 AND first_index IN "
                     "(SELECT first_index FROM samples WHERE run_id=?1 ORDER BY first_index LIMIT ?2)",
                     "purge run");
        st.bind(1, id).bind(2, std::max<std::int64_t>(1, max_chunks));
        st.run();
        const std::int64_t removed = db_.changes();
        if (removed == 0) {
            // No samples left: the run itself goes (only a run marked deleting).
            Statement row(db_, "DELETE FROM runs WHERE id=?1 AND deleting=1", "purge run");
            row.bind(1, id);
            row.run();
        }
        tx.commit();
        return removed;
    });
}

std::int64_t RunStore::reclaim(std::int64_t max_pages) {
    return freeing("reclaim free pages", [&] {
        std::lock_guard<std::mutex> lock(mutex_);
        db_.exec(("PRAGMA incremental_vacuum(" + std::to_string(std::max<std::int64_t>(1, max_pages)) + ")").c_str(),
                 "reclaim free pages");
        Statement st(db_, "PRAGMA freelist_count", "reclaim free pages");
        return st.step() ? st.int64(0) : 0;
    });
}

void RunStore::checkpoint() {
    freeing("checkpoint the WAL", [&] {
        std::lock_guard<std::mutex> lock(mutex_);
        if (db_.in_memory()) return;
        db_.exec("PRAGMA wal_checkpoint(TRUNCATE)", "checkpoint the WAL");
    });
}

bool RunStore::set_finished_after_start(std::int64_t id, double seconds) {
    return freeing("set finished", [&] {
        std::lock_guard<std::mutex> lock(mutex_);
        Statement st(db_,
                     "UPDATE runs SET finished=strftime('%Y-%m-%dT%H:%M:%fZ', started, ?2) "
                     "WHERE id=?1 AND started IS NOT NULL",
                     "set finished");
        char modifier[48];
        std::snprintf(modifier, sizeof modifier, "%+.3f seconds", seconds);  // SQLite's date modifier
        st.bind(1, id).bind(2, std::string(modifier));
        st.run();
        return db_.changes() > 0;
    });
}

int RunStore::schema_version() {
    std::lock_guard<std::mutex> lock(mutex_);
    return user_version(db_);
}

void RunStore::mark_interrupted() {
    interrupted_.clear();  // a failed attempt (read-only) leaves nothing behind
    Transaction tx(db_, "mark interrupted runs");
    {
        // A run still queued never started: the process ended before its loop did.
        Statement st(db_, "SELECT id FROM runs WHERE status IN ('running','queued') ORDER BY id",
                     "mark interrupted runs");
        while (st.step()) interrupted_.push_back(st.int64(0));
    }
    // An identification the process died in never finished: its result is lost, its spec kept.
    Statement(db_,
              "UPDATE identifications SET status='interrupted', finished=" FULCRUM_NOW
              ", "
              "error='the process ended while the identification was running' WHERE status='running'",
              "mark interrupted identifications")
        .run();
    if (!interrupted_.empty()) {
        Statement(db_,
                  "UPDATE runs SET status='interrupted', finished=" FULCRUM_NOW
                  ", "
                  "error=CASE WHEN error<>'' THEN error WHEN status='queued' "
                  "THEN 'the process ended before the run started' "
                  "ELSE 'the process ended while the run was running' END "
                  "WHERE status IN ('running','queued')",
                  "mark interrupted runs")
            .run();
    }
    tx.commit();
}

std::int64_t RunStore::create_run(const std::string& name, const std::string& plant, const nlohmann::json& spec,
                                  const nlohmann::json& layout) {
    const std::string cols = nlohmann::json(layout_names(layout)).dump();
    const std::string spec_text = spec.dump();
    const std::string layout_text = layout.dump();
    std::lock_guard<std::mutex> lock(mutex_);
    Statement st(db_,
                 "INSERT INTO runs(created, name, status, plant, spec, columns, layout) "
                 "VALUES(" FULCRUM_NOW ", ?1, 'queued', ?2, ?3, ?4, ?5)",
                 "create run");
    st.bind(1, name).bind(2, plant).bind(3, spec_text).bind(4, cols).bind(5, layout_text);
    st.run();
    return db_.last_insert_rowid();
}

bool RunStore::set_status(std::int64_t id, const std::string& status, const std::string& error) {
    if (!is_valid_status(status))
        throw std::invalid_argument("unknown run status \"" + status +
                                    "\" (queued, running, completed, stopped, failed, interrupted)");
    return freeing("set the status of run " + std::to_string(id), [&] {
        std::lock_guard<std::mutex> lock(mutex_);
        Statement st(db_,
                     "UPDATE runs SET status=?2, error=?3, "
                     "started=CASE WHEN ?2='running' AND started IS NULL THEN " FULCRUM_NOW
                     " ELSE started END, "
                     "finished=CASE WHEN ?4 THEN " FULCRUM_NOW
                     " ELSE finished END "
                     "WHERE id=?1",
                     "set run status");
        st.bind(1, id).bind(2, status).bind(3, error).bind(4, std::int64_t{is_final_status(status)});
        st.run();
        return db_.changes() > 0;
    });
}

bool RunStore::set_result(std::int64_t id, const nlohmann::json& K, const nlohmann::json& timing,
                          const nlohmann::json& metrics) {
    return freeing("set the result of run " + std::to_string(id), [&] {
        std::lock_guard<std::mutex> lock(mutex_);
        Statement st(db_,
                     "UPDATE runs SET K=COALESCE(?2, K), timing=COALESCE(?3, timing), "
                     "metrics=COALESCE(?4, metrics) WHERE id=?1",
                     "set run result");
        st.bind(1, id).bind_json_or_null(2, K).bind_json_or_null(3, timing).bind_json_or_null(4, metrics);
        st.run();
        return db_.changes() > 0;
    });
}

bool RunStore::rename(std::int64_t id, const std::string& name) {
    check_reserve(name.size(), "rename run");
    std::lock_guard<std::mutex> lock(mutex_);
    Statement st(db_, "UPDATE runs SET name=?2 WHERE id=?1", "rename run");
    st.bind(1, id).bind(2, name);
    st.run();
    return db_.changes() > 0;
}

bool RunStore::append_samples(std::int64_t id, std::int64_t first_index, const double* rows, std::int64_t row_count,
                              int cols) {
    if (row_count < 0 || cols <= 0 || (row_count > 0 && !rows))
        throw std::invalid_argument("append_samples: bad row_count / cols / data");
    // Encoded before taking the lock: run threads contend for it.
    std::vector<unsigned char> blob;
    encode_samples(rows, static_cast<std::size_t>(row_count) * static_cast<std::size_t>(cols), blob);
    // New data: it must leave the reserve free (a refused chunk stores nothing).
    if (row_count > 0) check_reserve(blob.size(), "append samples");

    std::lock_guard<std::mutex> lock(mutex_);
    Transaction tx(db_, "append samples");
    std::int64_t count = 0;
    std::vector<std::string> columns;
    {
        Statement st(db_, "SELECT sample_count, columns FROM runs WHERE id=?1", "append samples");
        st.bind(1, id);
        if (!st.step()) return false;
        count = st.int64(0);
        columns = parse_columns(st.text(1));
    }
    if (static_cast<std::size_t>(cols) != columns.size())
        throw std::invalid_argument("append_samples: run " + std::to_string(id) + " has " +
                                    std::to_string(columns.size()) + " columns, got " + std::to_string(cols));
    if (first_index != count)
        throw std::invalid_argument("append_samples: run " + std::to_string(id) + " has " + std::to_string(count) +
                                    " rows, chunk starts at " + std::to_string(first_index));
    if (row_count == 0) return true;
    {
        Statement st(db_,
                     "INSERT INTO samples(run_id, first_index, row_count, cols, data) "
                     "VALUES(?1, ?2, ?3, ?4, ?5)",
                     "append samples");
        st.bind(1, id).bind(2, first_index).bind(3, row_count).bind(4, std::int64_t{cols});
        st.bind_blob(5, blob.data(), blob.size());
        st.run();
    }
    {
        Statement st(db_, "UPDATE runs SET sample_count=?2 WHERE id=?1", "append samples");
        st.bind(1, id).bind(2, first_index + row_count);
        st.run();
    }
    tx.commit();
    return true;
}

std::optional<RunRow> RunStore::get(std::int64_t id) {
    static const std::string sql = std::string("SELECT ") + kRunColumns + " FROM runs WHERE id=?1 AND deleting=0";
    std::lock_guard<std::mutex> lock(mutex_);
    Statement st(db_, sql.c_str(), "get run");
    st.bind(1, id);
    if (!st.step()) return std::nullopt;
    return read_row(st);
}

namespace {
// The list's filter: ?1 plant, ?2 status, ?5 verdict ('' = any). The verdict lives in the
// metrics JSON (SQLite's JSON functions); a run without one counts as 'none'.
const char* const kRunFilter =
    " FROM runs WHERE deleting=0 AND (?1='' OR plant=?1) AND (?2='' OR status=?2) AND "
    "(?5='' OR COALESCE(CASE WHEN json_valid(metrics) THEN json_extract(metrics, '$.verdict.result') END, 'none')=?5)";
}  // namespace

std::vector<RunRow> RunStore::list(std::int64_t limit, std::int64_t offset, const std::string& plant,
                                   const std::string& status, const std::string& verdict) {
    static const std::string sql =
        std::string("SELECT ") + kRunColumns + kRunFilter + " ORDER BY id DESC LIMIT ?3 OFFSET ?4";
    std::lock_guard<std::mutex> lock(mutex_);
    Statement st(db_, sql.c_str(), "list runs");
    st.bind(1, plant).bind(2, status).bind(3, limit > 0 ? limit : std::int64_t{-1});
    st.bind(4, std::max<std::int64_t>(offset, 0)).bind(5, verdict);
    std::vector<RunRow> rows;
    while (st.step()) rows.push_back(read_row(st));
    return rows;
}

std::int64_t RunStore::count(const std::string& plant, const std::string& status, const std::string& verdict) {
    static const std::string sql = std::string("SELECT COUNT(*)") + kRunFilter;
    std::lock_guard<std::mutex> lock(mutex_);
    Statement st(db_, sql.c_str(), "count runs");
    st.bind(1, plant).bind(2, status).bind(5, verdict);
    return st.step() ? st.int64(0) : 0;
}

bool RunStore::remove(std::int64_t id) {
    if (!mark_deleting(id)) return false;
    while (purge_step(id, 256) > 0) {
    }
    // And the disk back: a partial import removed on a full disk frees its pages at once.
    while (reclaim(256) > 0) {
    }
    checkpoint();
    return true;
}

bool RunStore::run_exists(std::int64_t id, const char* operation) {
    std::lock_guard<std::mutex> lock(mutex_);
    Statement st(db_, "SELECT 1 FROM runs WHERE id=?1 AND deleting=0", operation);
    st.bind(1, id);
    return st.step();
}

bool RunStore::read_chunk(const char* sql, std::int64_t id, std::int64_t index, std::int64_t& first, std::int64_t& rows,
                          int& cols, std::vector<double>& data) {
    // One chunk per lock: the caller's callback then runs without it.
    std::lock_guard<std::mutex> lock(mutex_);
    Statement st(db_, sql, "read samples");
    st.bind(1, id).bind(2, index);
    if (!st.step()) return false;
    first = st.int64(0);
    rows = st.int64(1);
    cols = static_cast<int>(st.int64(2));
    const std::size_t n = static_cast<std::size_t>(rows) * static_cast<std::size_t>(cols);
    if (rows <= 0 || cols <= 0 || st.bytes(3) != n * kSampleBytes)
        throw Error("read samples", "corrupt chunk at row " + std::to_string(first) + " of run " + std::to_string(id));
    decode_samples(st.blob(3), st.bytes(3), data);
    return true;
}

namespace {
// The next chunk starting at or after ?2: a range on the primary key (run_id, first_index).
const char* const kChunkFrom =
    "SELECT first_index, row_count, cols, data FROM samples "
    "WHERE run_id=?1 AND first_index>=?2 ORDER BY first_index LIMIT 1";
// The chunk holding row ?2 (chunks are contiguous, so it is the last one starting at or
// before it). Searching by first_index <= ?2 keeps this an index seek; a condition on
// first_index + row_count would scan the run's chunks from the start on every call.
const char* const kChunkHolding =
    "SELECT first_index, row_count, cols, data FROM samples "
    "WHERE run_id=?1 AND first_index<=?2 ORDER BY first_index DESC LIMIT 1";
}  // namespace

bool RunStore::for_each_chunk(std::int64_t id, const ChunkFn& fn) {
    if (!run_exists(id, "read samples")) return false;
    std::vector<double> data;
    std::int64_t next = 0, first = 0, rows = 0;
    int cols = 0;
    while (read_chunk(kChunkFrom, id, next, first, rows, cols, data)) {
        fn(first, data.data(), rows, cols);
        next = first + rows;
    }
    return true;
}

std::int64_t RunStore::read_rows(std::int64_t id, std::int64_t from_index, std::int64_t max_rows, const ChunkFn& fn) {
    if (from_index < 0) throw std::invalid_argument("read_rows: from_index " + std::to_string(from_index) + " < 0");
    if (!run_exists(id, "read samples")) return -1;
    std::vector<double> data;
    std::int64_t next = from_index, delivered = 0, first = 0, rows = 0;
    int cols = 0;
    // The first chunk may start before from_index: hand over only its tail.
    if (read_chunk(kChunkHolding, id, from_index, first, rows, cols, data) && first + rows > from_index) {
        const std::int64_t skip = from_index - first;
        fn(from_index, data.data() + skip * cols, rows - skip, cols);
        delivered = rows - skip;
        next = first + rows;
    }
    while ((max_rows <= 0 || delivered < max_rows) && read_chunk(kChunkFrom, id, next, first, rows, cols, data)) {
        fn(first, data.data(), rows, cols);
        delivered += rows;
        next = first + rows;
    }
    return next;
}

}  // namespace fulcrum::db
