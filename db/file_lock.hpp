#pragma once
// fulcrum::db::FileLock — one process per database file: an exclusive flock(2) on the
// database file itself, held as long as the object lives (RAII; movable, not copyable).
//
// Why: a second server on the same file would take the first one's running runs for dead
// ones and mark them interrupted. Why the file itself: a lock belongs to the inode, so every
// name of the file meets the same lock — a symlink, a hard link, "./a.db" from another
// folder, the absolute path. (A lock file named after the path, "<path>.lock", was one lock
// per spelling of the path.) The kernel releases a flock when its descriptor closes, and so
// when the process dies, kill -9 included: a crash never leaves a stale lock.
//
// flock and SQLite's own locks: SQLite locks the file with POSIX fcntl locks, which on Linux
// are another kind of lock and do not conflict with a flock. But closing any descriptor of
// the file drops every POSIX lock this process holds on it (SQLite's "How To Corrupt",
// 2.2), so the descriptor here is opened once, before SQLite opens the file, and closed only
// by release(): the owner must close its SQLite connection first (RunStore declares the lock
// before the connection, so it is destroyed after it). A second FileLock on a file this
// process holds is refused before it opens anything (a process-wide table of the held
// files), so a refusal never closes a descriptor under a live connection of this process.
// (On NFS, Linux emulates flock with a POSIX lock on the whole file, which other SQLite
// readers would then meet; SQLite's WAL does not work over NFS anyway.)
//
// The holder is named from /proc/locks (the pid that took the flock on this device and
// inode); "another process" when it is not found there.
#include <sys/types.h>

#include <string>

namespace fulcrum::db {

class FileLock {
public:
    // Opens `path` (created, empty, when it does not exist: SQLite takes an empty file for an
    // empty database) and locks it (LOCK_EX | LOCK_NB, never waits). Throws
    // db::Error("open <path>", ...):
    //   "the database is in use by process <pid> (<path>); stop that server or pass another
    //    --db" (or "by another process" when the holder's pid is not found),
    //   "<path> is not a regular file",
    //   "cannot open <path>: <strerror>", "cannot lock <path>: <strerror>".
    explicit FileLock(const std::string& path);
    ~FileLock();
    FileLock(FileLock&& other) noexcept;
    FileLock& operator=(FileLock&& other) noexcept;
    FileLock(const FileLock&) = delete;
    FileLock& operator=(const FileLock&) = delete;

    // The file the lock is on: the database, as its path was given.
    const std::string& lock_path() const { return lock_path_; }

private:
    void release() noexcept;

    std::string lock_path_;
    int fd_ = -1;
    dev_t dev_ = 0;
    ino_t ino_ = 0;
};

}  // namespace fulcrum::db
