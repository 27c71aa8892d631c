#include "db/run_store.hpp"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <cstdint>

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

// The lock of an on-disk file, its parent folders made first. In-memory databases and
// "file:" URIs (whose file name is not the path) take none.
std::optional<FileLock> lock_for(const std::string& path) {
    if (path.empty() || path == ":memory:" || path.rfind("file:", 0) == 0) return std::nullopt;
    const auto parent = std::filesystem::path(path).parent_path();
    std::error_code ec;
    if (!parent.empty()) std::filesystem::create_directories(parent, ec);
    if (ec) throw Error("open " + path, "cannot create " + parent.string() + ": " + ec.message());
    return std::optional<FileLock>(std::in_place, path);
}

}  // namespace

const std::vector<std::string>& statuses() {
    static const std::vector<std::string> s{"queued",  "running", "completed",
                                            "stopped", "failed",  "interrupted"};
    return s;
}

bool is_valid_status(const std::string& status) {
    const auto& s = statuses();
    return std::find(s.begin(), s.end(), status) != s.end();
}

bool is_final_status(const std::string& status) {
    return status == "completed" || status == "stopped" || status == "failed" ||
           status == "interrupted";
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
    migrate(db_, kMigrations, kMigrationCount);
    if (pragma_int("PRAGMA auto_vacuum") != 2 && !db_.in_memory()) {
        db_.exec("PRAGMA auto_vacuum=INCREMENTAL", "set auto_vacuum");
        db_.exec("VACUUM", "vacuum " + path + " to turn on incremental vacuum");
    }
    mark_interrupted();
}

void RunStore::set_max_bytes(std::uint64_t bytes) {
    std::lock_guard<std::mutex> lock(mutex_);
    Statement ps(db_, "PRAGMA page_size", "read page_size");
    const std::int64_t page = ps.step() ? ps.int64(0) : 65536;
    // 0 asks for SQLite's own maximum; the pragma cannot go below the file's current size.
    const std::int64_t pages = bytes ? std::max<std::int64_t>(1, static_cast<std::int64_t>(bytes / page)) : 4294967294LL;
    db_.exec(("PRAGMA max_page_count=" + std::to_string(pages)).c_str(), "set max_page_count");
}

std::uint64_t RunStore::used_bytes() {
    std::lock_guard<std::mutex> lock(mutex_);
    auto value = [this](const char* sql) {
        Statement st(db_, sql, "read file size");
        return st.step() ? st.int64(0) : 0;
    };
    const std::int64_t page = value("PRAGMA page_size");
    return static_cast<std::uint64_t>(std::max<std::int64_t>(0, value("PRAGMA page_count") - value("PRAGMA freelist_count")) * page);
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
    Statement st(db_,
                 "SELECT id FROM runs WHERE status='interrupted' AND metrics IS NULL AND deleting=0 ORDER BY id",
                 "list interrupted runs");
    std::vector<std::int64_t> ids;
    while (st.step()) ids.push_back(st.int64(0));
    return ids;
}

bool RunStore::mark_deleting(std::int64_t id) {
    std::lock_guard<std::mutex> lock(mutex_);
    Statement st(db_, "UPDATE runs SET deleting=1 WHERE id=?1 AND deleting=0", "delete run");
    st.bind(1, id);
    st.run();
    return db_.changes() > 0;
}

std::vector<std::int64_t> RunStore::deleting_runs() {
    std::lock_guard<std::mutex> lock(mutex_);
    Statement st(db_, "SELECT id FROM runs WHERE deleting=1 ORDER BY id", "list deleted runs");
    std::vector<std::int64_t> ids;
    while (st.step()) ids.push_back(st.int64(0));
    return ids;
}

std::int64_t RunStore::purge_step(std::int64_t id, std::int64_t max_chunks) {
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
}

std::int64_t RunStore::reclaim(std::int64_t max_pages) {
    std::lock_guard<std::mutex> lock(mutex_);
    db_.exec(("PRAGMA incremental_vacuum(" + std::to_string(std::max<std::int64_t>(1, max_pages)) + ")").c_str(),
             "reclaim free pages");
    Statement st(db_, "PRAGMA freelist_count", "reclaim free pages");
    return st.step() ? st.int64(0) : 0;
}

void RunStore::checkpoint() {
    std::lock_guard<std::mutex> lock(mutex_);
    if (db_.in_memory()) return;
    db_.exec("PRAGMA wal_checkpoint(TRUNCATE)", "checkpoint the WAL");
}

bool RunStore::set_finished_after_start(std::int64_t id, double seconds) {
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
}

int RunStore::schema_version() {
    std::lock_guard<std::mutex> lock(mutex_);
    return user_version(db_);
}

void RunStore::mark_interrupted() {
    Transaction tx(db_, "mark interrupted runs");
    {
        // A run still queued never started: the process ended before its loop did.
        Statement st(db_, "SELECT id FROM runs WHERE status IN ('running','queued') ORDER BY id",
                     "mark interrupted runs");
        while (st.step()) interrupted_.push_back(st.int64(0));
    }
    // An identification the process died in never finished: its result is lost, its spec kept.
    Statement(db_,
              "UPDATE identifications SET status='interrupted', finished=" FULCRUM_NOW ", "
              "error='the process ended while the identification was running' WHERE status='running'",
              "mark interrupted identifications")
        .run();
    if (!interrupted_.empty()) {
        Statement(db_,
                  "UPDATE runs SET status='interrupted', finished=" FULCRUM_NOW ", "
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
    std::lock_guard<std::mutex> lock(mutex_);
    Statement st(db_,
                 "UPDATE runs SET status=?2, error=?3, "
                 "started=CASE WHEN ?2='running' AND started IS NULL THEN " FULCRUM_NOW
                 " ELSE started END, "
                 "finished=CASE WHEN ?4 THEN " FULCRUM_NOW " ELSE finished END "
                 "WHERE id=?1",
                 "set run status");
    st.bind(1, id).bind(2, status).bind(3, error).bind(4, std::int64_t{is_final_status(status)});
    st.run();
    return db_.changes() > 0;
}

bool RunStore::set_result(std::int64_t id, const nlohmann::json& K, const nlohmann::json& timing,
                          const nlohmann::json& metrics) {
    std::lock_guard<std::mutex> lock(mutex_);
    Statement st(db_,
                 "UPDATE runs SET K=COALESCE(?2, K), timing=COALESCE(?3, timing), "
                 "metrics=COALESCE(?4, metrics) WHERE id=?1",
                 "set run result");
    st.bind(1, id).bind_json_or_null(2, K).bind_json_or_null(3, timing).bind_json_or_null(4, metrics);
    st.run();
    return db_.changes() > 0;
}

bool RunStore::rename(std::int64_t id, const std::string& name) {
    std::lock_guard<std::mutex> lock(mutex_);
    Statement st(db_, "UPDATE runs SET name=?2 WHERE id=?1", "rename run");
    st.bind(1, id).bind(2, name);
    st.run();
    return db_.changes() > 0;
}

bool RunStore::append_samples(std::int64_t id, std::int64_t first_index, const double* rows,
                              std::int64_t row_count, int cols) {
    if (row_count < 0 || cols <= 0 || (row_count > 0 && !rows))
        throw std::invalid_argument("append_samples: bad row_count / cols / data");
    // Encoded before taking the lock: run threads contend for it.
    std::vector<unsigned char> blob;
    encode_samples(rows, static_cast<std::size_t>(row_count) * static_cast<std::size_t>(cols), blob);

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
    static const std::string sql = std::string("SELECT ") + kRunColumns + kRunFilter + " ORDER BY id DESC LIMIT ?3 OFFSET ?4";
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
    return true;
}

bool RunStore::run_exists(std::int64_t id, const char* operation) {
    std::lock_guard<std::mutex> lock(mutex_);
    Statement st(db_, "SELECT 1 FROM runs WHERE id=?1 AND deleting=0", operation);
    st.bind(1, id);
    return st.step();
}

bool RunStore::read_chunk(const char* sql, std::int64_t id, std::int64_t index, std::int64_t& first,
                          std::int64_t& rows, int& cols, std::vector<double>& data) {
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

std::int64_t RunStore::read_rows(std::int64_t id, std::int64_t from_index, std::int64_t max_rows,
                                 const ChunkFn& fn) {
    if (from_index < 0)
        throw std::invalid_argument("read_rows: from_index " + std::to_string(from_index) + " < 0");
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
