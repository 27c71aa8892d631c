// db/file_lock.hpp: one holder per file, across processes and within one, whatever name the
// file is reached by; the refusal names the holder's pid; the kernel releases the lock when
// the holder goes, kill -9 included.
#include <catch2/catch.hpp>

#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <utility>

#include "db/file_lock.hpp"
#include "db/sqlite/error.hpp"
#include "db_test_support.hpp"

using fulcrum::db::Error;
using fulcrum::db::FileLock;
using fulcrum::db::test::TempDir;

namespace {

std::string refusal(const std::string& path) {
    try {
        FileLock second(path);
    } catch (const Error& e) {
        return e.what();
    }
    return "(no refusal: the lock was taken)";
}

std::string in_use_by(const std::string& path, const std::string& holder) {
    return "open " + path + ": the database is in use by " + holder + " (" + path +
           "); stop that server or pass another --db";
}

// A child process that takes the lock, reports, then waits for a byte (or its end).
struct Holder {
    pid_t pid = -1;
    int to_child = -1;
    explicit Holder(const std::string& path) {
        int up[2], down[2];
        REQUIRE(pipe(up) == 0);
        REQUIRE(pipe(down) == 0);
        pid = fork();
        REQUIRE(pid >= 0);
        if (pid == 0) {
            close(up[0]);
            close(down[1]);
            char ok = 'y';
            try {
                FileLock lock(path);
                if (write(up[1], &ok, 1) != 1) _exit(3);
                char c;
                (void)!read(down[0], &c, 1);  // until the parent says so or dies
                _exit(0);
            } catch (const std::exception& e) {
                const std::string msg = std::string("child: ") + e.what() + "\n";
                (void)!write(2, msg.data(), msg.size());
                _exit(2);
            }
        }
        close(up[1]);
        close(down[0]);
        to_child = down[1];
        char c = 0;
        REQUIRE(read(up[0], &c, 1) == 1);
        close(up[0]);
    }
    int finish(int sig = 0) {
        if (sig) kill(pid, sig);
        close(to_child);
        int status = 0;
        REQUIRE(waitpid(pid, &status, 0) == pid);
        return status;
    }
};

}  // namespace

TEST_CASE("file lock: a second lock in the same process is refused, naming this pid", "[db][lock]") {
    TempDir dir;
    const auto path = dir.file();
    FileLock first(path);
    CHECK(first.lock_path() == path);
    CHECK(std::filesystem::is_regular_file(path));  // made, empty, for SQLite to open
    CHECK(std::filesystem::file_size(path) == 0);
    CHECK(refusal(path) == in_use_by(path, "process " + std::to_string(::getpid())));
    // A refused attempt leaves the holder's lock alone.
    CHECK(refusal(path) == in_use_by(path, "process " + std::to_string(::getpid())));
    CHECK_FALSE(std::filesystem::exists(path + ".lock"));  // no lock file beside it
}

TEST_CASE("file lock: released when its holder is destroyed or moved from", "[db][lock]") {
    TempDir dir;
    const auto path = dir.file();
    { FileLock a(path); }
    FileLock b(path);  // free again
    FileLock c(std::move(b));
    CHECK(c.lock_path() == path);
    CHECK_THAT(refusal(path), Catch::Matchers::StartsWith("open " + path + ": the database is in use by process"));
    {
        FileLock d = std::move(c);  // the lock moves on; the moved-from objects release nothing
    }
    FileLock e(path);
    CHECK(e.lock_path() == path);
}

TEST_CASE("file lock: another process's lock is refused with its pid, and freed when it exits or is killed",
          "[db][lock]") {
    TempDir dir;
    const auto path = dir.file();
    {
        Holder child(path);
        CHECK(refusal(path) == in_use_by(path, "process " + std::to_string(child.pid)));
        const int status = child.finish();
        CHECK(WIFEXITED(status));
        CHECK(WEXITSTATUS(status) == 0);
    }
    { FileLock mine(path); }
    {
        Holder child(path);
        CHECK(refusal(path) == in_use_by(path, "process " + std::to_string(child.pid)));
        const int status = child.finish(SIGKILL);
        CHECK(WIFSIGNALED(status));
    }
    FileLock mine(path);  // no stale lock after kill -9
}

TEST_CASE("file lock: every name of the file meets the same lock: symlink, hard link, relative path", "[db][lock]") {
    TempDir dir;
    const auto path = dir.file("a.db");
    std::filesystem::create_directory(dir.path / "other");
    const std::string symlink = dir.file("other/sym.db"), hardlink = dir.file("other/hard.db");
    std::ofstream(path).close();  // an empty database file, for the links
    std::filesystem::create_symlink(path, symlink);
    std::filesystem::create_hard_link(path, hardlink);
    const std::string relative = "./" + std::filesystem::relative(path, std::filesystem::current_path()).string();
    for (const std::string& held_as : {path, symlink, hardlink}) {
        INFO("held as " << held_as);
        {
            FileLock mine(held_as);
            for (const std::string& other : {path, symlink, hardlink, relative})
                CHECK(refusal(other) == in_use_by(other, "process " + std::to_string(::getpid())));
        }
        Holder child(held_as);
        for (const std::string& other : {path, symlink, hardlink, relative})
            CHECK(refusal(other) == in_use_by(other, "process " + std::to_string(child.pid)));
        child.finish();
    }
}

TEST_CASE("file lock: a file that cannot be made or is not a regular file is an Error naming it and the reason",
          "[db][lock]") {
    const std::string path = "/nonexistent-fulcrum-dir/fulcrum.db";
    try {
        FileLock lock(path);
        FAIL("locked a file in a folder that does not exist");
    } catch (const Error& e) {
        CHECK(std::string(e.what()) == "open " + path + ": cannot open " + path + ": " + std::strerror(ENOENT));
        CHECK(e.code() == 0);
    }
    TempDir dir;
    const std::string fifo = dir.file("fifo");
    REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
    for (const std::string& odd : {std::string("/dev/null"), dir.path.string(), fifo})
        CHECK(refusal(odd) == "open " + odd + ": " + odd + " is not a regular file; --db names a database file");
}
