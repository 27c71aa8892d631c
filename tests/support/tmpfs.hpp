#pragma once
// A tmpfs of the test's own (mount(2): root, as in CI), for a database on a disk the test can
// fill to the last byte; and the REQUIRE_TMPFS guard that skips a test, with a warning, where
// mounting is not permitted.
#include <fcntl.h>
#include <sys/mount.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <cerrno>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "support/raw_sqlite.hpp"

namespace fulcrum::test {

// A tmpfs of `mib` MiB mounted on a fresh folder, unmounted (and the folder removed) by the
// destructor. ok() is false, with why, when mounting is not permitted.
struct Tmpfs {
    std::string path;
    bool mounted = false;
    std::string why;
    explicit Tmpfs(int mib) {
        char p[] = "/tmp/fulcrum-full-disk-XXXXXX";
        if (!mkdtemp(p)) throw std::runtime_error("mkdtemp failed");
        path = p;
        const std::string options = "size=" + std::to_string(mib) + "m";
        if (::mount("tmpfs", path.c_str(), "tmpfs", 0, options.c_str()) == 0) mounted = true;
        else why = std::string("mount -t tmpfs -o ") + options + " tmpfs " + path + ": " + std::strerror(errno);
    }
    ~Tmpfs() {
        if (mounted) ::umount2(path.c_str(), MNT_DETACH);
        ::rmdir(path.c_str());
    }
    bool ok() const { return mounted; }
    std::string db() const { return path + "/fulcrum.db"; }
    // Free bytes for an unprivileged writer, from the kernel (statvfs).
    std::uint64_t free_bytes() const {
        struct statvfs st {};
        REQUIRE(::statvfs(path.c_str(), &st) == 0);
        return static_cast<std::uint64_t>(st.f_bavail) * st.f_frsize;
    }
    // Fills the disk to the last byte with a file of the test's own; its bytes.
    std::uint64_t fill(const std::string& name = "filler") const {
        const std::string file = path + "/" + name;
        const int fd = ::open(file.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
        REQUIRE(fd >= 0);
        std::vector<char> block(64 * 1024, 'x');
        std::uint64_t written = 0;
        for (std::size_t size = block.size(); size > 0; size /= 2)
            for (;;) {
                const ssize_t n = ::write(fd, block.data(), size);
                if (n <= 0) break;
                written += static_cast<std::uint64_t>(n);
            }
        ::close(fd);
        return written;
    }
    void remove(const std::string& name = "filler") const { std::filesystem::remove(path + "/" + name); }
    // Leaves the store at `db` no byte at all, as a disk another program filled: its WAL
    // emptied (a checkpoint from a connection of this process, which stays open so that the
    // WAL keeps no slack to reuse), its ballast file gone, then every free byte taken.
    std::unique_ptr<RawSqlite> take_everything(const std::string& db) const {
        auto raw = std::make_unique<RawSqlite>(db);
        raw->checkpoint(db);
        std::filesystem::remove(db + ".ballast");
        fill();
        return raw;
    }
};

}  // namespace fulcrum::test

#define REQUIRE_TMPFS(fs)                                                  \
    if (!(fs).ok()) {                                                      \
        WARN("skipped: this test needs a tmpfs of its own: " << (fs).why); \
        return;                                                            \
    }
