#include "db/run_store.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include <sqlite3.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>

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
};
constexpr int kMigrationCount = static_cast<int>(sizeof kMigrations / sizeof kMigrations[0]);
static_assert(kMigrationCount == RunStore::kSchemaVersion, "one migration per schema version");

#define FULCRUM_NOW "strftime('%Y-%m-%dT%H:%M:%fZ','now')"

const char* const kRunColumns =
    "id, created, name, status, plant, spec, columns, K, timing, metrics, error, "
    "sample_count, started, finished";

constexpr bool kLittleEndian =
#if defined(__BYTE_ORDER__) && defined(__ORDER_BIG_ENDIAN__) && __BYTE_ORDER__ == __ORDER_BIG_ENDIAN__
    false;
#else
    true;
#endif

void encode(const double* in, std::size_t n, std::vector<unsigned char>& out) {
    out.resize(n * 8);
    std::memcpy(out.data(), in, n * 8);
    if (!kLittleEndian)
        for (std::size_t i = 0; i < n; ++i) std::reverse(out.begin() + i * 8, out.begin() + i * 8 + 8);
}

void decode(const void* blob, std::size_t n, std::vector<double>& out) {
    out.resize(n);
    if (kLittleEndian) {
        if (n) std::memcpy(out.data(), blob, n * 8);
        return;
    }
    const auto* p = static_cast<const unsigned char*>(blob);
    for (std::size_t i = 0; i < n; ++i) {
        unsigned char b[8];
        for (int k = 0; k < 8; ++k) b[k] = p[i * 8 + 7 - k];
        std::memcpy(&out[i], b, 8);
    }
}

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

// A cached prepared statement in use: reset and unbound when it goes out of scope.
class RunStore::Stmt {
public:
    Stmt(RunStore& store, const char* sql, const char* operation)
        : store_(store), st_(store.prepare(sql)), op_(operation) {}
    ~Stmt() {
        sqlite3_reset(st_);
        sqlite3_clear_bindings(st_);
    }
    Stmt(const Stmt&) = delete;
    Stmt& operator=(const Stmt&) = delete;

    Stmt& bind(int i, std::int64_t v) { return check(sqlite3_bind_int64(st_, i, v)); }
    Stmt& bind(int i, const std::string& v) {
        return check(sqlite3_bind_text(st_, i, v.data(), static_cast<int>(v.size()),
                                       SQLITE_TRANSIENT));
    }
    Stmt& bind_json_or_null(int i, const nlohmann::json& v) {
        if (v.is_null()) return check(sqlite3_bind_null(st_, i));
        return bind(i, v.dump());
    }
    Stmt& bind_blob(int i, const void* p, std::size_t n) {
        return check(sqlite3_bind_blob64(st_, i, p, n, SQLITE_STATIC));
    }
    // True: a row is ready; false: done.
    bool step() {
        const int rc = sqlite3_step(st_);
        if (rc == SQLITE_ROW) return true;
        if (rc == SQLITE_DONE) return false;
        store_.fail(op_, rc);
    }
    void run() {
        while (step()) {
        }
    }
    sqlite3_stmt* get() const { return st_; }
    std::int64_t int64(int c) const { return sqlite3_column_int64(st_, c); }
    std::string text(int c) const {
        const auto* p = reinterpret_cast<const char*>(sqlite3_column_text(st_, c));
        return p ? std::string(p, static_cast<std::size_t>(sqlite3_column_bytes(st_, c)))
                 : std::string();
    }

private:
    Stmt& check(int rc) {
        if (rc != SQLITE_OK) store_.fail(op_, rc);
        return *this;
    }
    RunStore& store_;
    sqlite3_stmt* st_;
    const char* op_;
};

// BEGIN IMMEDIATE ... COMMIT; rolls back unless committed.
class RunStore::Transaction {
public:
    Transaction(RunStore& store, const char* operation) : store_(store), op_(operation) {
        Stmt(store_, "BEGIN IMMEDIATE", op_).run();
    }
    ~Transaction() {
        if (!done_) sqlite3_exec(store_.db_, "ROLLBACK", nullptr, nullptr, nullptr);
    }
    Transaction(const Transaction&) = delete;
    Transaction& operator=(const Transaction&) = delete;
    void commit() {
        Stmt(store_, "COMMIT", op_).run();
        done_ = true;
    }

private:
    RunStore& store_;
    const char* op_;
    bool done_ = false;
};

void RunStore::fail(const std::string& operation, int rc) {
    std::string msg = db_ ? sqlite3_errmsg(db_) : sqlite3_errstr(rc);
    throw Error(operation, msg + " (" + std::to_string(rc) + ")");
}

sqlite3_stmt* RunStore::prepare(const char* sql) {
    auto it = cache_.find(sql);
    if (it != cache_.end()) return it->second;
    sqlite3_stmt* st = nullptr;
    const int rc = sqlite3_prepare_v3(db_, sql, -1, SQLITE_PREPARE_PERSISTENT, &st, nullptr);
    if (rc != SQLITE_OK) fail(std::string("prepare ") + sql, rc);
    cache_.emplace(sql, st);
    return st;
}

// Runs every statement of a fixed script (schema text, no values), each prepared in turn.
void RunStore::exec(const char* sql, const char* operation) {
    const char* tail = sql;
    while (tail && *tail) {
        sqlite3_stmt* st = nullptr;
        const char* next = nullptr;
        int rc = sqlite3_prepare_v2(db_, tail, -1, &st, &next);
        if (rc != SQLITE_OK) fail(operation, rc);
        tail = next;
        if (!st) continue;  // whitespace or comment
        while ((rc = sqlite3_step(st)) == SQLITE_ROW) {
        }
        sqlite3_finalize(st);
        if (rc != SQLITE_DONE) fail(operation, rc);
    }
}

RunStore::RunStore(const std::string& path) : path_(path) {
    const bool memory = path == ":memory:" || path.rfind("file:", 0) == 0;
    if (!memory) {
        const auto parent = std::filesystem::path(path).parent_path();
        std::error_code ec;
        if (!parent.empty()) std::filesystem::create_directories(parent, ec);
        if (ec) throw Error("open " + path, "cannot create " + parent.string() + ": " + ec.message());
        lock_exclusive();
    }
    const int rc = sqlite3_open_v2(path.c_str(), &db_,
                                   SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_URI,
                                   nullptr);
    if (rc != SQLITE_OK) {
        std::string msg = db_ ? sqlite3_errmsg(db_) : sqlite3_errstr(rc);
        sqlite3_close_v2(db_);
        db_ = nullptr;
        unlock();
        throw Error("open " + path, msg);
    }
    try {
        sqlite3_extended_result_codes(db_, 1);
        sqlite3_busy_timeout(db_, 5000);
        {
            Stmt st(*this, "PRAGMA journal_mode=WAL", "set journal_mode");
            if (st.step() && !memory && st.text(0) != "wal")
                throw Error("set journal_mode", "WAL refused, journal_mode is " + st.text(0));
        }
        exec("PRAGMA foreign_keys=ON", "set foreign_keys");
        exec("PRAGMA synchronous=NORMAL", "set synchronous");
        migrate();
        mark_interrupted();
    } catch (...) {
        for (auto& kv : cache_) sqlite3_finalize(kv.second);
        cache_.clear();
        sqlite3_close_v2(db_);
        db_ = nullptr;
        unlock();  // no destructor runs for a constructor that throws
        throw;
    }
}

RunStore::~RunStore() {
    for (auto& kv : cache_) sqlite3_finalize(kv.second);
    sqlite3_close_v2(db_);
    unlock();
}

void RunStore::unlock() {
    if (lock_fd_ >= 0) ::close(lock_fd_);  // releases the flock
    lock_fd_ = -1;
}

// One process per file: a second server on the same file would take the first one's running
// runs for dead ones and mark them interrupted (see mark_interrupted). The lock is a flock on
// "<path>.lock", not on the database itself: closing any other descriptor of the database
// would drop SQLite's own POSIX locks. The kernel releases it when the process dies, kill -9
// included, so a crash never leaves a stale lock behind.
void RunStore::lock_exclusive() {
    const std::string lock_path = path_ + ".lock";
    lock_fd_ = ::open(lock_path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (lock_fd_ < 0) throw Error("open " + path_, "cannot open " + lock_path + ": " + std::strerror(errno));
    if (::flock(lock_fd_, LOCK_EX | LOCK_NB) != 0) {
        char pid[32] = {};
        const ssize_t n = ::pread(lock_fd_, pid, sizeof pid - 1, 0);
        ::close(lock_fd_);
        lock_fd_ = -1;
        std::string holder = n > 0 ? std::string(pid, static_cast<std::size_t>(n)) : std::string("another process");
        while (!holder.empty() && (holder.back() == '\n' || holder.back() == ' ')) holder.pop_back();
        throw Error("open " + path_, "the database is in use by " + (n > 0 ? "process " + holder : holder) +
                                         " (" + lock_path + "); stop that server or pass another --db");
    }
    const std::string me = std::to_string(::getpid()) + "\n";
    if (::ftruncate(lock_fd_, 0) == 0 && ::pwrite(lock_fd_, me.data(), me.size(), 0) < 0) {
        // The pid is only for the message above; the lock itself holds.
    }
}

int RunStore::schema_version() {
    std::lock_guard<std::mutex> lock(mutex_);
    Stmt st(*this, "PRAGMA user_version", "read user_version");
    return st.step() ? static_cast<int>(st.int64(0)) : 0;
}

void RunStore::migrate() {
    Transaction tx(*this, "migrate");
    int version = 0;
    {
        Stmt st(*this, "PRAGMA user_version", "read user_version");
        if (st.step()) version = static_cast<int>(st.int64(0));
    }
    if (version > kSchemaVersion)
        throw Error("migrate " + path_, "schema version " + std::to_string(version) +
                                            " is newer than this build's " +
                                            std::to_string(kSchemaVersion));
    if (version == kSchemaVersion) {
        tx.commit();
        return;
    }
    for (int v = version; v < kSchemaVersion; ++v) exec(kMigrations[v], "migrate");
    // PRAGMA takes no parameters; the value is this build's constant.
    const std::string set_version = "PRAGMA user_version=" + std::to_string(kSchemaVersion);
    exec(set_version.c_str(), "set user_version");
    tx.commit();
}

void RunStore::mark_interrupted() {
    Transaction tx(*this, "mark interrupted runs");
    {
        // A run still queued never started: the process ended before its loop did.
        Stmt st(*this, "SELECT id FROM runs WHERE status IN ('running','queued') ORDER BY id",
                "mark interrupted runs");
        while (st.step()) interrupted_.push_back(st.int64(0));
    }
    if (!interrupted_.empty()) {
        Stmt(*this,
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

std::int64_t RunStore::create_run(const std::string& name, const std::string& plant,
                                  const nlohmann::json& spec,
                                  const std::vector<std::string>& columns) {
    const std::string cols = nlohmann::json(columns).dump();
    const std::string spec_text = spec.dump();
    std::lock_guard<std::mutex> lock(mutex_);
    Stmt st(*this,
            "INSERT INTO runs(created, name, status, plant, spec, columns) "
            "VALUES(" FULCRUM_NOW ", ?1, 'queued', ?2, ?3, ?4)",
            "create run");
    st.bind(1, name).bind(2, plant).bind(3, spec_text).bind(4, cols);
    st.run();
    return sqlite3_last_insert_rowid(db_);
}

bool RunStore::set_status(std::int64_t id, const std::string& status, const std::string& error) {
    if (!is_valid_status(status))
        throw std::invalid_argument("unknown run status \"" + status +
                                    "\" (queued, running, completed, stopped, failed, interrupted)");
    std::lock_guard<std::mutex> lock(mutex_);
    Stmt st(*this,
            "UPDATE runs SET status=?2, error=?3, "
            "started=CASE WHEN ?2='running' AND started IS NULL THEN " FULCRUM_NOW
            " ELSE started END, "
            "finished=CASE WHEN ?4 THEN " FULCRUM_NOW " ELSE finished END "
            "WHERE id=?1",
            "set run status");
    st.bind(1, id).bind(2, status).bind(3, error).bind(4, std::int64_t{is_final_status(status)});
    st.run();
    return sqlite3_changes(db_) > 0;
}

bool RunStore::set_result(std::int64_t id, const nlohmann::json& K, const nlohmann::json& timing,
                          const nlohmann::json& metrics) {
    std::lock_guard<std::mutex> lock(mutex_);
    Stmt st(*this,
            "UPDATE runs SET K=COALESCE(?2, K), timing=COALESCE(?3, timing), "
            "metrics=COALESCE(?4, metrics) WHERE id=?1",
            "set run result");
    st.bind(1, id).bind_json_or_null(2, K).bind_json_or_null(3, timing).bind_json_or_null(4, metrics);
    st.run();
    return sqlite3_changes(db_) > 0;
}

bool RunStore::rename(std::int64_t id, const std::string& name) {
    std::lock_guard<std::mutex> lock(mutex_);
    Stmt st(*this, "UPDATE runs SET name=?2 WHERE id=?1", "rename run");
    st.bind(1, id).bind(2, name);
    st.run();
    return sqlite3_changes(db_) > 0;
}

bool RunStore::append_samples(std::int64_t id, std::int64_t first_index, const double* rows,
                              std::int64_t row_count, int cols) {
    if (row_count < 0 || cols <= 0 || (row_count > 0 && !rows))
        throw std::invalid_argument("append_samples: bad row_count / cols / data");
    std::vector<unsigned char> blob;
    encode(rows, static_cast<std::size_t>(row_count) * static_cast<std::size_t>(cols), blob);

    std::lock_guard<std::mutex> lock(mutex_);
    Transaction tx(*this, "append samples");
    std::int64_t count = 0;
    std::vector<std::string> columns;
    {
        Stmt st(*this, "SELECT sample_count, columns FROM runs WHERE id=?1", "append samples");
        st.bind(1, id);
        if (!st.step()) return false;
        count = st.int64(0);
        columns = parse_columns(st.text(1));
    }
    if (static_cast<std::size_t>(cols) != columns.size())
        throw std::invalid_argument("append_samples: run " + std::to_string(id) + " has " +
                                    std::to_string(columns.size()) + " columns, got " +
                                    std::to_string(cols));
    if (first_index != count)
        throw std::invalid_argument("append_samples: run " + std::to_string(id) + " has " +
                                    std::to_string(count) + " rows, chunk starts at " +
                                    std::to_string(first_index));
    if (row_count == 0) return true;
    {
        Stmt st(*this,
                "INSERT INTO samples(run_id, first_index, row_count, cols, data) "
                "VALUES(?1, ?2, ?3, ?4, ?5)",
                "append samples");
        st.bind(1, id).bind(2, first_index).bind(3, row_count).bind(4, std::int64_t{cols});
        st.bind_blob(5, blob.data(), blob.size());
        st.run();
    }
    {
        Stmt st(*this, "UPDATE runs SET sample_count=?2 WHERE id=?1", "append samples");
        st.bind(1, id).bind(2, first_index + row_count);
        st.run();
    }
    tx.commit();
    return true;
}

RunRow RunStore::read_row(sqlite3_stmt* st) {
    auto text = [&](int c) {
        const auto* p = reinterpret_cast<const char*>(sqlite3_column_text(st, c));
        return p ? std::string(p, static_cast<std::size_t>(sqlite3_column_bytes(st, c)))
                 : std::string();
    };
    auto json_or_null = [&](int c) {
        if (sqlite3_column_type(st, c) == SQLITE_NULL) return nlohmann::json();
        auto j = nlohmann::json::parse(text(c), nullptr, false);
        if (j.is_discarded()) throw Error("read run", "stored JSON does not parse");
        return j;
    };
    auto opt_text = [&](int c) -> std::optional<std::string> {
        if (sqlite3_column_type(st, c) == SQLITE_NULL) return std::nullopt;
        return text(c);
    };
    RunRow r;
    r.id = sqlite3_column_int64(st, 0);
    r.created = text(1);
    r.name = text(2);
    r.status = text(3);
    r.plant = text(4);
    r.spec = json_or_null(5);
    r.columns = parse_columns(text(6));
    r.K = json_or_null(7);
    r.timing = json_or_null(8);
    r.metrics = json_or_null(9);
    r.error = text(10);
    r.sample_count = sqlite3_column_int64(st, 11);
    r.started = opt_text(12);
    r.finished = opt_text(13);
    return r;
}

std::optional<RunRow> RunStore::get(std::int64_t id) {
    static const std::string sql = std::string("SELECT ") + kRunColumns + " FROM runs WHERE id=?1";
    std::lock_guard<std::mutex> lock(mutex_);
    Stmt st(*this, sql.c_str(), "get run");
    st.bind(1, id);
    if (!st.step()) return std::nullopt;
    return read_row(st.get());
}

std::vector<RunRow> RunStore::list(std::int64_t limit, std::int64_t offset,
                                   const std::string& plant, const std::string& status) {
    static const std::string sql =
        std::string("SELECT ") + kRunColumns +
        " FROM runs WHERE (?1='' OR plant=?1) AND (?2='' OR status=?2) "
        "ORDER BY id DESC LIMIT ?3 OFFSET ?4";
    std::lock_guard<std::mutex> lock(mutex_);
    Stmt st(*this, sql.c_str(), "list runs");
    st.bind(1, plant).bind(2, status).bind(3, limit > 0 ? limit : std::int64_t{-1});
    st.bind(4, std::max<std::int64_t>(offset, 0));
    std::vector<RunRow> rows;
    while (st.step()) rows.push_back(read_row(st.get()));
    return rows;
}

std::int64_t RunStore::count(const std::string& plant, const std::string& status) {
    std::lock_guard<std::mutex> lock(mutex_);
    Stmt st(*this,
            "SELECT COUNT(*) FROM runs WHERE (?1='' OR plant=?1) AND (?2='' OR status=?2)",
            "count runs");
    st.bind(1, plant).bind(2, status);
    return st.step() ? st.int64(0) : 0;
}

bool RunStore::remove(std::int64_t id) {
    std::lock_guard<std::mutex> lock(mutex_);
    Stmt st(*this, "DELETE FROM runs WHERE id=?1", "remove run");
    st.bind(1, id);
    st.run();
    return sqlite3_changes(db_) > 0;
}

bool RunStore::run_exists(std::int64_t id, const char* operation) {
    std::lock_guard<std::mutex> lock(mutex_);
    Stmt st(*this, "SELECT 1 FROM runs WHERE id=?1", operation);
    st.bind(1, id);
    return st.step();
}

bool RunStore::read_chunk(const char* sql, std::int64_t id, std::int64_t index, std::int64_t& first,
                          std::int64_t& rows, int& cols, std::vector<double>& data) {
    // One chunk per lock: the caller's callback then runs without it.
    std::lock_guard<std::mutex> lock(mutex_);
    Stmt st(*this, sql, "read samples");
    st.bind(1, id).bind(2, index);
    if (!st.step()) return false;
    first = st.int64(0);
    rows = st.int64(1);
    cols = static_cast<int>(st.int64(2));
    const std::size_t n = static_cast<std::size_t>(rows) * static_cast<std::size_t>(cols);
    const int bytes = sqlite3_column_bytes(st.get(), 3);
    if (rows <= 0 || cols <= 0 || static_cast<std::size_t>(bytes) != n * 8)
        throw Error("read samples",
                    "corrupt chunk at row " + std::to_string(first) + " of run " + std::to_string(id));
    decode(sqlite3_column_blob(st.get(), 3), n, data);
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
    while ((max_rows <= 0 || delivered < max_rows) &&
           read_chunk(kChunkFrom, id, next, first, rows, cols, data)) {
        fn(first, data.data(), rows, cols);
        delivered += rows;
        next = first + rows;
    }
    return next;
}

std::string csv_header(const std::vector<std::string>& columns) {
    std::string out;
    for (std::size_t i = 0; i < columns.size(); ++i) {
        if (i) out += ',';
        out += columns[i];
    }
    out += '\n';
    return out;
}

void append_csv_rows(std::string& out, const std::vector<std::string>& columns, const double* data,
                     std::int64_t rows, int cols) {
    // 0: %.6f (time), 1: %.10g, 2: integer (mode), as spec::write_csv.
    std::vector<int> kind(static_cast<std::size_t>(std::max(cols, 0)), 1);
    for (std::size_t c = 0; c < kind.size() && c < columns.size(); ++c) {
        if (c == 0) kind[c] = 0;
        else if (columns[c] == "mode") kind[c] = 2;
    }
    char buf[64];
    for (std::int64_t r = 0; r < rows; ++r) {
        const double* row = data + r * cols;
        for (int c = 0; c < cols; ++c) {
            const int k = kind[static_cast<std::size_t>(c)];
            const char* sep = c ? "," : "";
            if (k == 0)
                std::snprintf(buf, sizeof buf, "%s%.6f", sep, row[c]);
            else if (k == 2 && std::isfinite(row[c]))
                std::snprintf(buf, sizeof buf, "%s%lld", sep, static_cast<long long>(row[c]));
            else
                std::snprintf(buf, sizeof buf, "%s%.10g", sep, row[c]);
            out += buf;
        }
        out += '\n';
    }
}

bool RunStore::export_csv(std::int64_t id, std::ostream& out) {
    std::vector<std::string> columns;
    {
        std::lock_guard<std::mutex> lock(mutex_);
        Stmt st(*this, "SELECT columns FROM runs WHERE id=?1", "export csv");
        st.bind(1, id);
        if (!st.step()) return false;
        columns = parse_columns(st.text(0));
    }
    const std::string header = csv_header(columns);
    out.write(header.data(), static_cast<std::streamsize>(header.size()));
    std::string text;
    return for_each_chunk(id, [&](std::int64_t, const double* data, std::int64_t rows, int cols) {
        text.clear();
        append_csv_rows(text, columns, data, rows, cols);
        out.write(text.data(), static_cast<std::streamsize>(text.size()));
    });
}

}  // namespace fulcrum::db
