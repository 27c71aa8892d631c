#pragma once
// fulcrum::db::FileLock — one process per database file: an exclusive flock(2) on
// "<path>.lock", held as long as the object lives (RAII; movable, not copyable).
//
// Why: a second server on the same file would take the first one's running runs for dead
// ones and mark them interrupted. Why a separate file: closing any other descriptor of the
// database itself would drop SQLite's own POSIX locks on it. The kernel releases a flock when
// its descriptor closes, and so when the process dies, kill -9 included: a crash never leaves
// a stale lock. The lock file stays on disk and holds the holder's pid, for the message below.
//
// flock locks belong to an open file description, so a second FileLock on the same path is
// refused in the same process too.
#include <string>

namespace fulcrum::db {

class FileLock {
public:
    // Creates "<path>.lock" if needed and locks it (LOCK_EX | LOCK_NB, never waits), then
    // writes this process's pid into it. Throws db::Error("open <path>", ...):
    //   "the database is in use by process <pid> (<path>.lock); stop that server or pass
    //    another --db" (or "by another process" when the holder's pid is not readable),
    //   "cannot open <path>.lock: <strerror>".
    explicit FileLock(const std::string& path);
    ~FileLock();
    FileLock(FileLock&& other) noexcept;
    FileLock& operator=(FileLock&& other) noexcept;
    FileLock(const FileLock&) = delete;
    FileLock& operator=(const FileLock&) = delete;

    const std::string& lock_path() const { return lock_path_; }

private:
    void release() noexcept;

    std::string lock_path_;
    int fd_ = -1;
};

}  // namespace fulcrum::db
