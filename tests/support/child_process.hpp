#pragma once
// `fulcrum <args...>` as a child process for the tests that drive the real executable
// (FULCRUM_CLI): started in a temporary directory, its stdout and stderr in files there, its
// port read from "listening on http://HOST:PORT", killed and reaped by the destructor.
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace fulcrum::test {

// A fresh directory under /tmp, removed with everything in it at the end of the scope.
struct TempDir {
    std::string path;
    TempDir() {
        char p[] = "/tmp/fulcrum-serve-test-XXXXXX";
        if (!mkdtemp(p)) throw std::runtime_error("mkdtemp failed");
        path = p;
    }
    ~TempDir() {
        std::error_code ec;
        std::filesystem::remove_all(path, ec);
    }
    TempDir(const TempDir&) = delete;
    TempDir& operator=(const TempDir&) = delete;
};

inline std::string slurp(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// `fulcrum <args...>` as a child process, stdout and stderr going to files in `dir`. The
// destructor SIGKILLs and reaps a child that is still there, so a failing REQUIRE never
// leaves a server behind.
class Child {
public:
    // `env`: extra NAME=VALUE entries for the child's environment; `max_files`: its
    // RLIMIT_NOFILE when > 0 (a server out of file descriptors).
    Child(const std::vector<std::string>& args, const std::string& dir, const std::string& tag,
          const std::vector<std::string>& env = {}, long max_files = 0)
        : out_path_(dir + "/" + tag + ".out"), err_path_(dir + "/" + tag + ".err") {
        // FULCRUM_TEST_CLI runs the tests against another build (an older one, to see them fail).
        const char* other = std::getenv("FULCRUM_TEST_CLI");
        std::vector<std::string> argv_s{other && *other ? other : FULCRUM_CLI};
        argv_s.insert(argv_s.end(), args.begin(), args.end());
        std::vector<char*> argv;
        for (auto& a : argv_s) argv.push_back(a.data());
        argv.push_back(nullptr);
        pid_ = fork();
        if (pid_ < 0) throw std::runtime_error("fork failed");
        if (pid_ == 0) {
            // The child: default signal handling (Catch2 installs handlers in the parent;
            // exec resets those, but not a blocked mask or an ignored SIGPIPE).
            sigset_t none;
            sigemptyset(&none);
            sigprocmask(SIG_SETMASK, &none, nullptr);
            ::signal(SIGPIPE, SIG_DFL);
            if (!freopen(out_path_.c_str(), "w", stdout) || !freopen(err_path_.c_str(), "w", stderr)) _exit(126);
            for (const auto& e : env) putenv(const_cast<char*>(e.c_str()));
            if (max_files > 0) {
                const rlimit lim{static_cast<rlim_t>(max_files), static_cast<rlim_t>(max_files)};
                if (setrlimit(RLIMIT_NOFILE, &lim) != 0) _exit(125);
            }
            execv(argv[0], argv.data());
            _exit(127);
        }
    }
    ~Child() {
        if (pid_ > 0) {
            kill(pid_, SIGKILL);
            int status = 0;
            waitpid(pid_, &status, 0);
        }
    }
    Child(const Child&) = delete;
    Child& operator=(const Child&) = delete;

    pid_t pid() const { return pid_; }
    bool running() const { return pid_ > 0; }
    std::string out() const { return slurp(out_path_); }
    std::string err() const { return slurp(err_path_); }

    void send_signal(int sig) const {
        if (pid_ > 0) kill(pid_, sig);
    }

    // Waits up to `timeout` for the child to exit. True when it did; `status` is its waitpid
    // status. False when it is still running.
    bool wait_exit(std::chrono::milliseconds timeout, int& status) {
        const auto deadline = std::chrono::steady_clock::now() + timeout;
        for (;;) {
            if (pid_ <= 0) {  // already reaped (by wait_listening)
                status = exit_status_;
                return true;
            }
            const pid_t r = waitpid(pid_, &status, WNOHANG);
            if (r == pid_) {
                pid_ = -1;
                exit_status_ = status;
                return true;
            }
            if (r < 0) throw std::runtime_error(std::string("waitpid: ") + std::strerror(errno));
            if (std::chrono::steady_clock::now() > deadline) return false;
            std::this_thread::sleep_for(std::chrono::milliseconds(5));
        }
    }

    // The port of "fulcrum serve: listening on http://127.0.0.1:PORT"; 0 when the line did not
    // come within `timeout` or the child exited first.
    unsigned short wait_listening(std::chrono::milliseconds timeout) {
        const auto deadline = std::chrono::steady_clock::now() + timeout;
        const std::string marker = "listening on http://";
        while (std::chrono::steady_clock::now() < deadline) {
            const std::string o = out();
            const auto at = o.find(marker);
            const auto eol = at == std::string::npos ? std::string::npos : o.find('\n', at);
            if (eol != std::string::npos) {
                // host:port or [v6]:port, then "," or " (" or the end of the line.
                const std::string rest = o.substr(at + marker.size(), eol - at - marker.size());
                const auto colon = rest.find(':', rest[0] == '[' ? rest.find(']') : 0);
                if (colon == std::string::npos) return 0;
                return static_cast<unsigned short>(std::strtoul(rest.c_str() + colon + 1, nullptr, 10));
            }
            if (pid_ <= 0 || waitpid(pid_, &exit_status_, WNOHANG) == pid_) {
                pid_ = -1;
                return 0;
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(10));
        }
        return 0;
    }

private:
    pid_t pid_ = -1;
    int exit_status_ = 0;
    std::string out_path_, err_path_;
};


// VmRSS and VmHWM (peak) of a process, in KiB; 0 when it is gone.
inline long proc_status_kib(pid_t pid, const char* key) {
    std::ifstream in("/proc/" + std::to_string(pid) + "/status");
    std::string line;
    const std::string k = std::string(key) + ":";
    while (std::getline(in, line))
        if (line.rfind(k, 0) == 0) return std::strtol(line.c_str() + k.size(), nullptr, 10);
    return 0;
}

// User + system CPU time of a process so far, in seconds (/proc/PID/stat fields 14, 15).
inline double proc_cpu_s(pid_t pid) {
    std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
    std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const auto close_paren = all.rfind(')');
    if (close_paren == std::string::npos) return 0;
    std::vector<std::string> f;
    std::string cur;
    for (std::size_t i = close_paren + 2; i < all.size(); ++i) {
        if (all[i] == ' ') {
            f.push_back(cur);
            cur.clear();
        } else {
            cur += all[i];
        }
    }
    // After "pid (comm) ": field 3 (state) is f[0], so utime (14) is f[11], stime (15) f[12].
    if (f.size() < 13) return 0;
    return (std::stod(f[11]) + std::stod(f[12])) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

}  // namespace fulcrum::test
