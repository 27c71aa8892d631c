#include "db/file_lock.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <mutex>
#include <set>
#include <sstream>
#include <utility>

#include "db/sqlite/error.hpp"

namespace fulcrum::db {

namespace {

using FileId = std::pair<dev_t, ino_t>;

// The files this process holds a FileLock on, by device and inode.
std::mutex& held_mutex() {
    static std::mutex m;
    return m;
}
std::set<FileId>& held() {
    static std::set<FileId> files;
    return files;
}
bool is_held(const FileId& id) {
    const std::lock_guard<std::mutex> guard(held_mutex());
    return held().count(id) != 0;
}

// The pid that holds a flock(LOCK_EX) on the file, from /proc/locks lines like
// "3: FLOCK  ADVISORY  WRITE 1234 fe:00:10952855 0 EOF" (device major:minor in hex); "" when
// none is listed (no /proc, another kind of file system).
std::string flock_holder(const FileId& id) {
    std::ifstream locks("/proc/locks");
    std::string line;
    while (std::getline(locks, line)) {
        std::istringstream in(line);
        std::string number, type, advisory, access, pid, where;
        in >> number >> type;
        if (type == "->") continue;  // a waiter, not a holder
        in >> advisory >> access >> pid >> where;
        if (type != "FLOCK" || access != "WRITE") continue;
        unsigned int maj = 0, min = 0;
        unsigned long long ino = 0;
        if (std::sscanf(where.c_str(), "%x:%x:%llu", &maj, &min, &ino) != 3) continue;
        if (maj == major(id.first) && min == minor(id.first) && ino == static_cast<unsigned long long>(id.second))
            return pid;
    }
    return "";
}

[[noreturn]] void throw_in_use(const std::string& path, const std::string& holder) {
    throw Error("open " + path, "the database is in use by " +
                                    (holder.empty() ? std::string("another process") : "process " + holder) + " (" +
                                    path + "); stop that server or pass another --db");
}

[[noreturn]] void throw_not_regular(const std::string& path) {
    throw Error("open " + path, path + " is not a regular file; --db names a database file");
}

}  // namespace

FileLock::FileLock(const std::string& path) : lock_path_(path) {
    // Refused before anything is opened when this process holds the file already: opening
    // and closing it here would drop the holder's SQLite locks (see the header).
    struct stat st {};
    if (::stat(path.c_str(), &st) == 0) {
        if (!S_ISREG(st.st_mode)) throw_not_regular(path);
        if (is_held({st.st_dev, st.st_ino})) throw_in_use(path, std::to_string(::getpid()));
    }
    // O_NONBLOCK: a FIFO put in the file's place meanwhile does not hang the open.
    fd_ = ::open(path.c_str(), O_RDONLY | O_CREAT | O_CLOEXEC | O_NOCTTY | O_NONBLOCK, 0644);
    if (fd_ < 0) throw Error("open " + path, "cannot open " + path + ": " + std::strerror(errno));
    if (::fstat(fd_, &st) != 0) {
        const int err = errno;
        release();  // no destructor runs for a constructor that throws
        throw Error("open " + path, "cannot stat " + path + ": " + std::strerror(err));
    }
    const FileId id{st.st_dev, st.st_ino};
    if (!S_ISREG(st.st_mode)) {
        release();
        throw_not_regular(path);
    }
    const std::lock_guard<std::mutex> guard(held_mutex());
    if (held().count(id) != 0) {  // taken by this process between the stat and the open
        release();
        throw_in_use(path, std::to_string(::getpid()));
    }
    if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
        const int err = errno;
        release();
        if (err != EWOULDBLOCK) throw Error("open " + path, "cannot lock " + path + ": " + std::strerror(err));
        throw_in_use(path, flock_holder(id));
    }
    held().insert(id);
    dev_ = id.first;
    ino_ = id.second;
}

FileLock::~FileLock() { release(); }

FileLock::FileLock(FileLock&& other) noexcept
    : lock_path_(std::move(other.lock_path_)),
      fd_(std::exchange(other.fd_, -1)),
      dev_(std::exchange(other.dev_, 0)),
      ino_(std::exchange(other.ino_, 0)) {}

FileLock& FileLock::operator=(FileLock&& other) noexcept {
    if (this != &other) {
        release();
        lock_path_ = std::move(other.lock_path_);
        fd_ = std::exchange(other.fd_, -1);
        dev_ = std::exchange(other.dev_, 0);
        ino_ = std::exchange(other.ino_, 0);
    }
    return *this;
}

void FileLock::release() noexcept {
    if (fd_ < 0) return;
    if (dev_ != 0 || ino_ != 0) {  // a lock taken, not a constructor's failed attempt
        const std::lock_guard<std::mutex> guard(held_mutex());
        held().erase({dev_, ino_});
    }
    ::close(fd_);  // releases the flock
    fd_ = -1;
    dev_ = 0;
    ino_ = 0;
}

}  // namespace fulcrum::db
