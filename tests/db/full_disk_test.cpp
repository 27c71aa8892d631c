// RunStore on a full disk (issue 19, point 4): a 16 MiB tmpfs of the test's own (root, as in
// CI; skipped with a warning where mount is not permitted). The facts checked are the
// kernel's: statvfs free bytes, the files' sizes and blocks.
#include <fcntl.h>
#include <sys/mount.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "db/run_store.hpp"
#include "db_test_support.hpp"

namespace {
using fulcrum::db::Error;
using fulcrum::db::RunStore;
using nlohmann::json;

struct SmallDisk {
    std::string path;
    bool mounted = false;
    std::string why;
    SmallDisk() {
        char p[] = "/tmp/fulcrum-db-full-XXXXXX";
        REQUIRE(mkdtemp(p) != nullptr);
        path = p;
        if (::mount("tmpfs", path.c_str(), "tmpfs", 0, "size=16m") == 0) mounted = true;
        else why = std::string("mount -t tmpfs -o size=16m tmpfs ") + path + ": " + std::strerror(errno);
    }
    ~SmallDisk() {
        if (mounted) ::umount2(path.c_str(), MNT_DETACH);
        ::rmdir(path.c_str());
    }
    std::uint64_t free_bytes() const {
        struct statvfs st {};
        REQUIRE(::statvfs(path.c_str(), &st) == 0);
        return static_cast<std::uint64_t>(st.f_bavail) * st.f_frsize;
    }
    void fill() const {
        const int fd = ::open((path + "/filler").c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
        REQUIRE(fd >= 0);
        std::vector<char> block(64 * 1024, 'x');
        for (std::size_t size = block.size(); size > 0; size /= 2)
            while (::write(fd, block.data(), size) > 0) {
            }
        ::close(fd);
    }
    void unfill() const { std::filesystem::remove(path + "/filler"); }
};

json three_columns() { return json::array({{{"name", "t"}}, {{"name", "x"}}, {{"name", "mode"}}}); }

// Appends 10,000-row chunks (240 KB) until the store refuses one; the chunks stored.
int fill_with_samples(RunStore& store, std::int64_t id) {
    std::vector<double> rows(3 * 10000, 1.0);
    int chunks = 0;
    try {
        for (; chunks < 1000; ++chunks) store.append_samples(id, chunks * 10000LL, rows.data(), 10000, 3);
    } catch (const Error& e) {
        INFO(e.what());
        CHECK(e.full());
    }
    return chunks;
}
}  // namespace

TEST_CASE("run store: on a full disk the ballast lets a delete through and the purge gives the space back",
          "[db][full_disk]") {
    SmallDisk disk;
    if (!disk.mounted) {
        WARN("skipped: " << disk.why);
        return;
    }
    const std::string path = disk.path + "/fulcrum.db";
    RunStore store(path);
    store.set_space(0, 2u << 20);
    struct stat st {};
    REQUIRE(::stat((path + ".ballast").c_str(), &st) == 0);
    CHECK(static_cast<std::uint64_t>(st.st_blocks) * 512 >= (2u << 20));  // preallocated, not sparse
    CHECK(store.ballast_held());
    const auto id = store.create_run("big", "seesaw", json::object(), three_columns());
    const int chunks = fill_with_samples(store, id);
    CHECK(chunks > 20);
    CHECK(store.get(id)->sample_count == chunks * 10000LL);  // the refused chunk left nothing
    disk.fill();
    REQUIRE(disk.free_bytes() == 0);
    // 100 %: the delete takes the ballast's room, the purge and checkpoint give the pages back.
    CHECK(store.mark_deleting(id));
    CHECK_FALSE(std::filesystem::exists(path + ".ballast"));
    while (store.purge_step(id, 32) > 0) {
    }
    while (store.reclaim(16) > 0) store.checkpoint();
    store.checkpoint();
    INFO("free after the purge: " << disk.free_bytes() << " bytes; file " << std::filesystem::file_size(path));
    CHECK(disk.free_bytes() > (8u << 20));
    CHECK(std::filesystem::file_size(path) < (1u << 20));
    CHECK(store.restore_ballast());
    CHECK(std::filesystem::exists(path + ".ballast"));
}

TEST_CASE(
    "run store: check_reserve names the disk and the reserve, and a store opened on a full disk is read-only "
    "until space returns",
    "[db][full_disk]") {
    SmallDisk disk;
    if (!disk.mounted) {
        WARN("skipped: " << disk.why);
        return;
    }
    const std::string path = disk.path + "/fulcrum.db";
    std::int64_t id = 0;
    // Another reader keeps the WAL and its index when the store closes, as a crash would.
    std::unique_ptr<fulcrum::db::test::Raw> keep;
    {
        RunStore store(path);
        keep = std::make_unique<fulcrum::db::test::Raw>(path);
        CHECK(keep->text("SELECT count(*) FROM runs") == "0");
        store.set_space(64ull << 20, 0);  // more than the disk has
        try {
            store.check_reserve(1000, "import run");
            FAIL("a 16 MiB disk kept a 64 MiB reserve");
        } catch (const Error& e) {
            CHECK(e.full());
            CHECK_THAT(e.what(), Catch::Matchers::StartsWith("import run: the disk holding " + path + " has ") &&
                                     Catch::Matchers::Contains("below the reserve of 64.0 MiB"));
        }
        id = store.create_run("r", "seesaw", json::object(), three_columns());
        std::vector<double> rows(3 * 100, 1.0);
        CHECK_THROWS_AS(store.append_samples(id, 0, rows.data(), 100, 3), Error);
        CHECK(store.get(id)->sample_count == 0);
        store.set_space(0, 0);
        store.append_samples(id, 0, rows.data(), 100, 3);
        store.set_status(id, "running");
    }
    disk.fill();
    RunStore store(path);  // the run left running cannot be marked: read-only, not a failure
    CHECK(store.read_only());
    CHECK_THAT(store.read_only_reason(), Catch::Matchers::Contains("full"));
    CHECK(store.get(id)->status == "running");
    CHECK_THROWS_AS(store.check_reserve(1), Error);
    CHECK_FALSE(store.try_writable());
    disk.unfill();
    CHECK(store.try_writable());
    CHECK_FALSE(store.read_only());
    CHECK(store.get(id)->status == "interrupted");
    CHECK(store.unscored_interrupted() == std::vector<std::int64_t>{id});
}

TEST_CASE("run store: a rig's latch is stored on a full disk, past the reserve, and read back after reopening",
          "[db][full_disk][rig_latch]") {
    SmallDisk disk;
    if (!disk.mounted) {
        WARN("skipped: " << disk.why);
        return;
    }
    const std::string path = disk.path + "/fulcrum.db";
    const fulcrum::db::RigLatchRow latch = fulcrum::db::test::tripped_latch();
    {
        RunStore store(path);
        store.set_space(4u << 20, 2u << 20);  // the reserve holds the ballast: appends stop before it
        REQUIRE(store.ballast_held());
        const auto id = store.create_run("big", "seesaw", json::object(), three_columns());
        CHECK(fill_with_samples(store, id) > 20);
        store.checkpoint();  // the WAL truncated: the latch needs new room on the disk
        disk.fill();
        REQUIRE(disk.free_bytes() == 0);
        CHECK_THROWS_AS(store.check_reserve(1), Error);  // data would be refused now
        REQUIRE(store.ballast_held());
        store.save_rig_latch(latch);  // a latch is not: the ballast makes room
        CHECK_FALSE(store.ballast_held());
    }
    disk.unfill();
    RunStore store(path);
    const auto rows = store.rig_latches();
    REQUIRE(rows.size() == 1);
    CHECK(rows[0].state == "fault");
    CHECK(rows[0].fault == latch.fault);
    CHECK(rows[0].run_id == latch.run_id);
}
