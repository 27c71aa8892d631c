#pragma once
// fulcrum::db::RunStore — the run repository of the lab server, on the SQLite layer of
// db/sqlite/ (Database, Statement, Transaction, migrate), db/file_lock.hpp and
// db/sample_blob.hpp. It owns what a run is in the file; it formats nothing (the one CSV
// writer is core/runtime/csv_writer.hpp).
//
// One file (e.g. ./data/fulcrum.db) holds every run: its spec, the layout of its samples,
// the gain K it used, its timing figures and metrics, and its samples. The schema is versioned
// with PRAGMA user_version and brought up to date by the migrations in run_store.cpp when the
// file is opened. The connection runs with journal_mode=WAL, foreign_keys=ON,
// synchronous=NORMAL, secure_delete=OFF (a delete writes only the pages that point at what
// it frees, so it fits on a full disk; Debian's SQLite turns it on) and a 200 ms busy
// timeout (kBusyTimeoutMs). Every statement is prepared once and bound; no SQL is built
// from values.
//
// Schema (version 5 = version 1 + runs.layout (v2) + runs.deleting (v3) + the
// identifications (v4) + the rigs' latches (v5), below); the file runs with
// auto_vacuum=INCREMENTAL (an older file is vacuumed once, on open, to get it):
//
//   CREATE TABLE runs(
//     id           INTEGER PRIMARY KEY AUTOINCREMENT,
//     created      TEXT NOT NULL,              -- UTC, "2025-01-31T12:34:56.789Z"
//     name         TEXT NOT NULL DEFAULT '',   -- user-given, may be renamed
//     status       TEXT NOT NULL CHECK(status IN ('queued','running','completed',
//                                                 'stopped','failed','interrupted')),
//     plant        TEXT NOT NULL,              -- "seesaw", "qube", "furuta", ...
//     spec         TEXT NOT NULL,              -- the full run spec, JSON
//     columns      TEXT NOT NULL,              -- JSON array of the column names (layout's names)
//     K            TEXT,                       -- JSON, the gain used (NULL until known)
//     timing       TEXT,                       -- JSON, timing figures
//     metrics      TEXT,                       -- JSON, run metrics
//     error        TEXT NOT NULL DEFAULT '',
//     sample_count INTEGER NOT NULL DEFAULT 0, -- rows stored in samples
//     started      TEXT,                       -- set when the status first becomes running
//     finished     TEXT,                       -- set on completed/stopped/failed/interrupted
//     layout       TEXT,                       -- v2: JSON array of {"name", "unit", "role"},
//                                              --     one per column; NULL for v1 runs
//     deleting     INTEGER NOT NULL DEFAULT 0);-- v3: 1 = deleted, samples being purged
//   CREATE INDEX runs_by_plant  ON runs(plant, id);
//   CREATE INDEX runs_by_status ON runs(status, id);
//   CREATE TABLE samples(
//     run_id      INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,
//     first_index INTEGER NOT NULL,   -- index of the chunk's first row in the run
//     row_count   INTEGER NOT NULL,
//     cols        INTEGER NOT NULL,
//     data        BLOB NOT NULL,      -- row_count * cols little-endian IEEE float64, row-major
//     PRIMARY KEY(run_id, first_index));
//   CREATE TABLE identifications(            -- v4: fulcrum identify / POST /api/identify
//     id INTEGER PRIMARY KEY AUTOINCREMENT, created TEXT NOT NULL, name TEXT NOT NULL DEFAULT '',
//     status TEXT NOT NULL CHECK(status IN ('running','completed','cancelled','failed','interrupted')),
//     plant TEXT NOT NULL, spec TEXT NOT NULL,  -- the identify spec, JSON
//     result TEXT,                              -- JSON, the report (NULL until it ends)
//     error TEXT NOT NULL DEFAULT '', finished TEXT);
//   CREATE TABLE identification_runs(        -- the stored runs it used, by role
//     identification_id INTEGER NOT NULL REFERENCES identifications(id) ON DELETE CASCADE,
//     run_id INTEGER NOT NULL, role TEXT NOT NULL CHECK(role IN ('estimation','validation')),
//     PRIMARY KEY(identification_id, role, run_id));
//   CREATE TABLE rig_latches(                -- v5: a physical rig's fault latch and counts
//     rig_id TEXT PRIMARY KEY,                 -- the server's id, "serial-ttyACM0"
//     driver TEXT NOT NULL, address TEXT NOT NULL,  -- "serial", "/dev/ttyACM0": what the id
//                                              --   was made of, for a change of the id scheme
//     state TEXT NOT NULL CHECK(state IN ('idle','fault')),
//     fault TEXT NOT NULL DEFAULT '',          -- the reason ('' when idle)
//     fault_at TEXT,                           -- UTC ISO 8601, when it latched (NULL when idle)
//     run_id INTEGER,                          -- the run that tripped it (NULL when idle)
//     faults INTEGER NOT NULL DEFAULT 0, runs INTEGER NOT NULL DEFAULT 0,  -- counts, kept by a reset
//     updated_at TEXT NOT NULL);               -- UTC, ms, the last write
//
// Samples are written as chunks, one transaction per append_samples() call (the server
// batches ~100-1000 rows per call). Chunks are contiguous: a chunk must start at the run's
// current sample_count, so the rows of a run are always rows 0 .. sample_count-1 with no gaps.
// A process killed mid-run therefore leaves every chunk committed before the crash intact.
//
// On open, every run whose status is `running` or `queued` (its process died) becomes
// `interrupted`, with `finished` set to the time of the open; their ids are kept in
// interrupted_on_open() so the server can compute their metrics from the stored samples and
// set_result() them.
//
// One store per file at a time: the constructor takes the FileLock on the file itself (its
// inode: a symlink, a hard link or another relative path meet the same lock) and
// throws db::Error naming the holder's pid when another store (this process or another) has
// the file open, so a second server cannot mark the first one's live runs interrupted.
// ":memory:" and "file:" URIs take no lock.
//
// Thread safety: one connection per RunStore, every call serialized by a mutex. WAL keeps
// readers cheap. for_each_chunk()/read_rows() take the lock per chunk and call the callback
// without it, so a slow consumer does not block run threads, and the callback may itself
// call the store.
//
// Errors: SQLite failures throw db::Error naming the operation and SQLite's message; bad
// arguments (unknown status, a layout that is not an array of named columns, wrong column
// count, non-contiguous chunk) throw std::invalid_argument; an unknown run id is not an
// error: false / std::nullopt / -1.

#include <cstdint>
#include <functional>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "db/file_lock.hpp"
#include "db/sqlite/database.hpp"
#include "db/sqlite/error.hpp"

namespace fulcrum::db {

// queued, running, completed, stopped, failed, interrupted.
const std::vector<std::string>& statuses();
bool is_valid_status(const std::string& status);
// completed, stopped, failed, interrupted: the run is over (sets `finished`).
bool is_final_status(const std::string& status);

// An identification's row (db/identification_rows.cpp).
struct IdentificationRow {
    std::int64_t id = 0;
    std::string created, name, status, plant;  // status: running, completed, cancelled, failed, interrupted
    nlohmann::json spec;                       // the identify spec
    nlohmann::json result;                     // null until it ends
    std::string error;
    std::optional<std::string> finished;
    std::vector<std::int64_t> estimation_runs, validation_runs;  // stored runs it used
};

// A physical rig's latch as stored (db/rig_latch_rows.cpp, table rig_latches). Keyed by the
// server's rig id; driver and address are what the id was made of, kept so that a later id
// scheme can re-key the stored rows by a migration.
struct RigLatchRow {
    std::string rig_id;       // "serial-ttyACM0"
    std::string driver;       // "serial"
    std::string address;      // "/dev/ttyACM0": the port
    std::string state;        // "idle" or "fault" (a running rig is never stored as such)
    std::string fault;        // fault: the reason; idle: empty
    std::string fault_at;     // fault: UTC ISO 8601, when it latched; idle: empty
    std::int64_t run_id = 0;  // fault: the run that tripped it; idle: 0
    std::int64_t faults = 0;  // faults latched on this rig since its row was made
    std::int64_t runs = 0;    // runs taken on it since then
    std::string updated_at;   // set by the store on each save (UTC, ms); ignored by save
};

struct RunRow {
    std::int64_t id = 0;
    std::string created;  // UTC ISO 8601 with milliseconds
    std::string name;
    std::string status;
    std::string plant;
    nlohmann::json spec;               // the full spec
    std::vector<std::string> columns;  // the column names, in row order
    nlohmann::json layout;             // [{"name", "unit", "role"}, ...]; null for a v1 run
    nlohmann::json K;                  // null until set_result
    nlohmann::json timing;             // null until set_result
    nlohmann::json metrics;            // null until set_result
    std::string error;                 // empty unless failed/interrupted
    std::int64_t sample_count = 0;
    std::optional<std::string> started;   // first time the status became running
    std::optional<std::string> finished;  // time the status became final
};

class RunStore {
public:
    static constexpr int kSchemaVersion = 5;
    // How long a write waits for another connection's lock before failing with a transient
    // Error (SQLITE_BUSY): short, since the store's mutex is held meanwhile.
    static constexpr int kBusyTimeoutMs = 200;

    // Opens or creates the file (and its parent folders), migrates it to kSchemaVersion,
    // then marks the runs left `running` or `queued` as `interrupted`. ":memory:" works too
    // (no WAL, no lock). Throws Error when the file cannot be opened, is locked by another
    // store, or is from a newer schema.
    explicit RunStore(const std::string& path);
    RunStore(const RunStore&) = delete;
    RunStore& operator=(const RunStore&) = delete;

    const std::string& path() const { return path_; }
    // PRAGMA user_version of the open file.
    int schema_version();
    // Runs found `running`/`queued` at open and marked `interrupted`, in id order.
    const std::vector<std::int64_t>& interrupted_on_open() const { return interrupted_; }
    // Interrupted runs with samples and no metrics yet, in id order: those of this open and
    // any whose scoring an earlier process did not finish (it died while recovering).
    std::vector<std::int64_t> unscored_interrupted();

    // A new run, status queued; returns its id. `layout` is the JSON array of the sample
    // columns, one object each: {"name": string, "unit": string, "role": string} ("unit" and
    // "role", when present, must be strings). `columns` is stored as the layout's names.
    // std::invalid_argument naming the problem when the layout is not a non-empty array of
    // objects with a string "name".
    std::int64_t create_run(const std::string& name, const std::string& plant, const nlohmann::json& spec,
                            const nlohmann::json& layout);
    // Sets status and error text (replacing the previous error). Becoming `running` sets
    // `started` (once); becoming final sets `finished`. Throws std::invalid_argument on an
    // unknown status; false when the run does not exist.
    bool set_status(std::int64_t id, const std::string& status, const std::string& error = "");
    // Stores the gain, timing figures and metrics; a null json leaves that field unchanged.
    bool set_result(std::int64_t id, const nlohmann::json& K, const nlohmann::json& timing,
                    const nlohmann::json& metrics);
    bool rename(std::int64_t id, const std::string& name);

    // Appends rows first_index .. first_index+row_count-1 (row-major, `cols` doubles a row) in
    // one transaction and updates sample_count. first_index must equal the run's sample_count
    // and cols its number of columns (std::invalid_argument otherwise). False: unknown run.
    bool append_samples(std::int64_t id, std::int64_t first_index, const double* rows, std::int64_t row_count,
                        int cols);

    std::optional<RunRow> get(std::int64_t id);
    // Newest first; empty plant / status / verdict means any. limit <= 0 means no limit.
    // verdict is the server's overall verdict, metrics.verdict.result: "pass", "fail", or
    // "none" (no verdict: still running, failed before its metrics, imported, stored before
    // verdicts existed).
    std::vector<RunRow> list(std::int64_t limit = 50, std::int64_t offset = 0, const std::string& plant = "",
                             const std::string& status = "", const std::string& verdict = "");
    std::int64_t count(const std::string& plant = "", const std::string& status = "", const std::string& verdict = "");
    // Deletes the run and its samples now, in steps of purge_step(), then gives the freed
    // pages back to the disk (reclaim, checkpoint); false when it did not exist. A server
    // deletes with mark_deleting() and purges in the background instead.
    bool remove(std::int64_t id);

    // ---- deleting in bounded steps, giving the disk back ------------------------------
    // Hides the run from get/list/count/reads at once (a quick update); false when there is
    // no such visible run. Its rows stay until purged; appends to it still work.
    bool mark_deleting(std::int64_t id);
    // Runs marked deleting and not yet purged (a restart resumes them).
    std::vector<std::int64_t> deleting_runs();
    // One transaction deleting at most max_chunks of the run's sample chunks; when none are
    // left, the run's row goes too. Returns the chunks deleted (0: the run is gone).
    std::int64_t purge_step(std::int64_t id, std::int64_t max_chunks);
    // Gives up to max_pages free pages back to the file system (incremental vacuum); returns
    // the free pages left in the file.
    std::int64_t reclaim(std::int64_t max_pages);
    // Copies the WAL into the file and truncates it (after a purge, so the disk shrinks).
    void checkpoint();

    // ---- space ---------------------------------------------------------------------------
    // Caps the file at `bytes` (PRAGMA max_page_count; 0: no cap). Past it, writes fail with
    // SQLITE_FULL (Error::full()) like a full disk.
    void set_max_bytes(std::uint64_t bytes);
    std::uint64_t max_bytes();   // the cap in bytes (SQLite's own maximum when none)
    std::uint64_t used_bytes();  // pages in use (not free) x page size
    // Free bytes on the file system of the file (for unprivileged users); UINT64_MAX in memory.
    std::uint64_t disk_available_bytes() const;

    // ---- space: the reserve, the ballast, read-only (no-ops in memory) -------------------
    // Writes that add data (append_samples, rename; the server's admission and the import
    // call check_reserve first) must leave `reserve_bytes` free on the file's disk (0: they
    // may fill it). `ballast_bytes` (0: none) is a preallocated file "<path>.ballast": when a
    // write that ends or frees something (a run's end, set_result, mark_deleting, purge_step,
    // reclaim, checkpoint, marking interrupted runs) fails with SQLITE_FULL, the store
    // deletes it and tries that write once more, so that a delete and its purge can proceed
    // on a full disk. It counts as part of the reserve. While it is released, writes that
    // add data are refused; it is made again (restore_ballast, check_reserve) once the disk
    // has room for it. set_space makes it now when there is room. The WAL is kept small
    // (checkpointed every kWalCheckpointPages, truncated to kWalLimitBytes) so that a
    // checkpoint fits in the ballast.
    static constexpr int kWalCheckpointPages = 64;             // 4 MiB of 64 KiB pages
    static constexpr std::int64_t kWalLimitBytes = 8ll << 20;  // WAL size kept after a checkpoint
    void set_space(std::uint64_t reserve_bytes, std::uint64_t ballast_bytes);
    // Throws Error::disk_full (full() true: the server's 507) naming the disk, its free bytes
    // and the reserve when writing `bytes_about_to_write` more would leave less than the
    // reserve, when the ballast is released and cannot be made again, or when the store is
    // read-only. Never touches the database; thread-safe. `operation` starts the message.
    void check_reserve(std::uint64_t bytes_about_to_write, const std::string& operation = "write");
    bool ballast_held() const;
    // Makes the ballast again when it was released and the disk has room; true when held
    // (or none is configured).
    bool restore_ballast();
    // True when the open could not store its own writes (marking interrupted runs) because
    // the disk is full: reads work, writes that add data are refused with the reason, runs
    // left `running` are not marked yet. try_writable() tries those writes again.
    bool read_only() const;
    std::string read_only_reason() const;
    // Retries the open's writes when read-only; true once the store is writable (then
    // unscored_interrupted() lists the runs it marked). Throws Error on a fault that is not
    // a full disk.
    bool try_writable();

    // An interrupted run's end, from what its samples say: started + `seconds` (the time of
    // its last stored sample). False when it has no start time.
    bool set_finished_after_start(std::int64_t id, double seconds);

    // Calls fn for each stored chunk in row order; `data` is row-major rows x cols and valid
    // only during the call. False when the run does not exist.
    using ChunkFn = std::function<void(std::int64_t first_index, const double* data, std::int64_t rows, int cols)>;
    bool for_each_chunk(std::int64_t id, const ChunkFn& fn);

    // A range read, for consumers that take a run piece by piece (the HTTP CSV stream): calls
    // fn for the stored rows from row `from_index` on, in row order, the chunk holding
    // from_index sliced so that the first call starts exactly at from_index. Stops once at
    // least max_rows rows were delivered (it delivers whole chunks after the first, so it may
    // deliver more); max_rows <= 0 means no limit. `data` is valid only during the call.
    // Returns the index one past the last row delivered, == from_index when there is nothing
    // from there on (from_index at or past sample_count), or -1 when the run does not exist.
    // Throws std::invalid_argument when from_index < 0.
    std::int64_t read_rows(std::int64_t id, std::int64_t from_index, std::int64_t max_rows, const ChunkFn& fn);

    // ---- identifications (db/identification_rows.cpp) -----------------------------------
    // A new one, status running, with the stored runs it reads; returns its id.
    std::int64_t create_identification(const std::string& name, const std::string& plant, const nlohmann::json& spec,
                                       const std::vector<std::int64_t>& estimation_runs,
                                       const std::vector<std::int64_t>& validation_runs);
    // Its end: completed (with the result), cancelled (with the result so far, or null),
    // interrupted (a server stop: the result so far), failed (with the error). std::invalid_argument on another status;
    // false: no such id.
    bool finish_identification(std::int64_t id, const std::string& status, const nlohmann::json& result,
                               const std::string& error = "");
    std::optional<IdentificationRow> get_identification(std::int64_t id);
    // Newest first, without their results' residual detail (the caller trims); limit <= 0: all.
    std::vector<IdentificationRow> list_identifications(std::int64_t limit = 50, std::int64_t offset = 0);
    std::int64_t count_identifications();

    // ---- the rigs' fault latches (db/rig_latch_rows.cpp) -------------------------------
    // Every stored row, by rig_id: rigs the server does not declare now included (a rig
    // unplugged for a day keeps its latch; the caller picks the ones it declares).
    std::vector<RigLatchRow> rig_latches();
    // Writes the row for row.rig_id (insert or replace), in one statement, stamping updated_at.
    // A latch is a write that ends something: it is stored on a full disk too (the ballast is
    // released for it, as for a run's end), and never waits for the disk reserve. A reset is
    // this call with state "idle" (fault, fault_at, run_id cleared; the counts kept).
    // std::invalid_argument naming the field: an empty rig_id, driver or address, a state other
    // than idle/fault, a fault without its reason, time or run, negative counts. db::Error
    // (transient(): busy, full(): the disk) when it cannot be stored; nothing is written then.
    void save_rig_latch(const RigLatchRow& row);

private:
    void mark_interrupted();
    // Runs `write` (which takes the lock itself); on SQLITE_FULL releases the ballast, when
    // held, and runs it once more.
    template <class F>
    auto freeing(const std::string& operation, F&& write) -> decltype(write()) {
        try {
            return write();
        } catch (const Error& e) {
            if (!e.full() || !release_ballast(operation + " (" + e.what() + ")")) throw;
        }
        return write();
    }
    // Deletes the ballast file, logging why (once per release); false when none was held.
    bool release_ballast(const std::string& why);
    bool on_disk() const;
    std::string ballast_path() const { return path_ + ".ballast"; }
    // Takes the lock, runs `sql` (a samples query bound with ?1 = id, ?2 = index, giving
    // first_index, row_count, cols, data) and decodes its first row; false when it has none.
    bool read_chunk(const char* sql, std::int64_t id, std::int64_t index, std::int64_t& first, std::int64_t& rows,
                    int& cols, std::vector<double>& data);
    bool run_exists(std::int64_t id, const char* operation);

    std::string path_;
    // Members in this order: the lock is taken before the file is opened and released after
    // it is closed; a constructor that throws unwinds both.
    std::optional<FileLock> lock_;
    Database db_;
    std::mutex mutex_;  // serializes every use of db_
    std::vector<std::int64_t> interrupted_;
    // The space policy; guarded by space_mutex_ (never held while taking mutex_).
    mutable std::mutex space_mutex_;
    std::uint64_t reserve_bytes_ = 0, ballast_bytes_ = 0;
    bool ballast_held_ = false;
    bool read_only_ = false;
    std::string read_only_reason_;
};

}  // namespace fulcrum::db
