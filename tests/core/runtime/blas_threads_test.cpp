// The numerics never start threads: the matrices are 4 x 4, and a threaded BLAS (OpenBLAS,
// which Debian's alternatives pick for libblas.so.3 once it is installed) starts its pool when
// it is loaded and lets it spin after each call. The top CMakeLists.txt links the reference
// BLAS and LAPACK statically for this reason, and makes the loader give Ceres' own
// libblas.so.3 and liblapack.so.3 the reference ones too (their directories by DT_RPATH);
// this test fails if a build loads a threaded one, or OpenBLAS at all (whose pool is one
// thread fewer than the cores: none on a machine of one). tests/CMakeLists.txt runs it a second
// time with OpenBLAS's directory first in LD_LIBRARY_PATH, so that it cannot pass because the
// machine's alternatives happen to pick another BLAS.
//
// Counted in a fresh process (this program re-run on the hidden child test below): a pool is
// started when the library is loaded, so only a new process shows it, and nothing that other
// test cases started in this one can be counted by mistake.
#include <catch2/catch.hpp>
#include <dirent.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>
#include <sys/wait.h>

#include "core/control/lqr.hpp"
#include "core/control/place.hpp"
#include "core/plants/plant_registry.hpp"
#include "core/runtime/estimator.hpp"
#include "core/runtime/runner.hpp"
#include "core/runtime/simulated_rig.hpp"

using namespace fulcrum::core;

namespace {

int threads_of_this_process() {
    int n = 0;
    DIR* d = opendir("/proc/self/task");
    if (!d) return -1;
    while (const dirent* e = readdir(d))
        if (e->d_name[0] != '.') ++n;
    closedir(d);
    return n;
}

// The shared libraries of this process whose names say BLAS or LAPACK (for the message).
std::string blas_libraries_mapped() {
    std::ifstream maps("/proc/self/maps");
    std::string line, out;
    while (std::getline(maps, line)) {
        const auto slash = line.rfind('/');
        if (slash == std::string::npos) continue;
        const std::string name = line.substr(slash + 1);
        if ((name.find("blas") != std::string::npos || name.find("lapack") != std::string::npos) &&
            out.find(name) == std::string::npos)
            out += (out.empty() ? "" : ", ") + name;
    }
    return out.empty() ? "none" : out;
}

}  // namespace

TEST_CASE("child: a design and a simulated run leave the process with its one thread", "[.][blas_threads_child]") {
    const auto plant = make_plant("seesaw");
    const StateSpace lin = plant->linearize(Eigen::VectorXd::Zero(4), Eigen::VectorXd::Zero(1));
    const Eigen::MatrixXd Q = Eigen::Vector4d(2000, 6000, 0, 0).asDiagonal();
    const LqrResult lq = lqr(lin.A, lin.B, Q, Eigen::MatrixXd::Constant(1, 1, 10.0));
    const PlaceResult pl = place(lin.A, lin.B, {{-7, 0}, {-1.7025, 1.1532}, {-1.7025, -1.1532}, {-13.5729, 0}});
    REQUIRE(lq.K.allFinite());
    REQUIRE(pl.K.allFinite());

    SimulatedRigConfig rc;
    rc.saturation_v = 6.0;
    Eigen::VectorXd x0(4);
    x0 << -0.374, 0.212232037043, 0, 0;
    const double dt = 1e-3;
    SimulatedRig rig(*plant, rc, x0, dt);
    StateFeedbackConfig c;
    c.K = lq.K;
    c.x_op = Eigen::VectorXd::Zero(4);
    c.u_op = Eigen::VectorXd::Zero(1);
    auto ctl = make_state_feedback(c, make_high_pass(4, {0, 1}, {2, 3}, dt, 50.0), dt);
    Recording rec(rig.layout(), sample_count(1.0, dt));
    REQUIRE(run_experiment(rig, *ctl, rec, 1.0, dt, RunOptions{}).status() == "completed");

    const int threads = threads_of_this_process();
    std::printf("blas-threads-child: %d thread(s); BLAS/LAPACK shared libraries mapped: %s\n", threads,
                blas_libraries_mapped().c_str());
    INFO("BLAS/LAPACK shared libraries mapped: " << blas_libraries_mapped());
    CHECK(threads == 1);
    CHECK(blas_libraries_mapped().find("openblas") == std::string::npos);
}

TEST_CASE("the numerics start no threads (no threaded BLAS is loaded)", "[blas][threads]") {
    char exe[4096];
    const ssize_t len = readlink("/proc/self/exe", exe, sizeof exe - 1);
    REQUIRE(len > 0);
    exe[len] = '\0';
    const std::string cmd = "'" + std::string(exe) + "' '[blas_threads_child]' --warn NoTests 2>&1";
    FILE* p = popen(cmd.c_str(), "r");
    REQUIRE(p != nullptr);
    std::string out;
    char buf[512];
    while (std::fgets(buf, sizeof buf, p)) out += buf;
    const int status = pclose(p);
    INFO("child output:\n" << out);
    // The child ran (its line is there) and every check in it passed.
    REQUIRE(out.find("blas-threads-child: ") != std::string::npos);
    CHECK(out.find("blas-threads-child: 1 thread(s)") != std::string::npos);
    CHECK(WIFEXITED(status));
    CHECK(WEXITSTATUS(status) == 0);
}
