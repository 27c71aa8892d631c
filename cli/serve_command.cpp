#include "cli/serve_command.hpp"

#include <boost/asio/io_context.hpp>
#include <boost/asio/signal_set.hpp>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <fstream>
#include <iostream>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <type_traits>

#include "cli/output.hpp"
#include "core/log/logger.hpp"
#include "server/lab.hpp"
#include "server/server.hpp"

namespace fulcrum::cli {
namespace {

const char* const kServeUsage =
    "usage: fulcrum serve [--host 127.0.0.1] [--port 8080] [--db ./data/fulcrum.db] [--web DIR] "
    "[--token-file FILE | --token SECRET] [--limit NAME=VALUE]... [--rig PORT]... [--log-level info]\n"
    "  --rig PORT: a serial rig (the Arduino pendulum's firmware) runs may name as rig.port, e.g. /dev/ttyACM0\n"
    "  the token may also come from the environment: FULCRUM_TOKEN (--token is visible to every user in ps)\n"
    "  limits (docs/api.md): max_json_depth, max_states, max_connections, worker_threads, max_queued_heavy,\n"
    "  max_name_bytes, max_runs, max_realtime_runs, max_identify_jobs, max_identify_samples, max_substeps_per_sample,\n"
    "  min_realtime_dt_s, max_samples_per_run, max_recording_bytes, disk_reserve_bytes, max_db_bytes, "
    "store_ballast_bytes,\n"
    "  body_limit, max_import_bytes, ws_queue_bytes, ws_max_queue_bytes, max_connections_per_client, header_timeout_s";

// --limit NAME=VALUE onto the config; false (with `why`) for an unknown name or a bad value.
bool set_limit(server::Config& c, const std::string& arg, std::string& why) {
    const auto eq = arg.find('=');
    if (eq == std::string::npos || eq == 0) {
        why = "--limit needs NAME=VALUE, got \"" + arg + "\"";
        return false;
    }
    const std::string name = arg.substr(0, eq), text = arg.substr(eq + 1);
    char* end = nullptr;
    errno = 0;
    const double v = std::strtod(text.c_str(), &end);
    if (text.empty() || *end != '\0' || errno == ERANGE || !(v >= 0)) {
        why = "--limit " + name + ": \"" + text + "\" is not a number >= 0";
        return false;
    }
    auto whole = [&](auto& field, double lo) {
        using T = std::decay_t<decltype(field)>;
        if (v != std::floor(v) || v < lo || v > 1e15) {
            why = "--limit " + name + " must be a whole number >= " + std::to_string(static_cast<long long>(lo));
            return false;
        }
        field = static_cast<T>(v);
        return true;
    };
    if (name == "max_json_depth") return whole(c.max_json_depth, 1);
    if (name == "max_states") return whole(c.max_states, 1);
    if (name == "max_connections") return whole(c.max_connections, 1);
    if (name == "worker_threads") return whole(c.worker_threads, 1);
    if (name == "max_queued_heavy") return whole(c.max_queued_heavy, 1);
    if (name == "max_name_bytes") return whole(c.max_name_bytes, 0);
    if (name == "max_runs") return whole(c.max_runs, 1);
    if (name == "max_realtime_runs") return whole(c.max_realtime_runs, 0);
    if (name == "max_identify_jobs") return whole(c.max_identify_jobs, 1);
    if (name == "max_identify_samples") return whole(c.max_identify_samples, 2);
    if (name == "max_substeps_per_sample") return whole(c.max_substeps_per_sample, 1);
    if (name == "max_samples_per_run") return whole(c.max_samples_per_run, 1);
    if (name == "max_recording_bytes") return whole(c.max_recording_bytes, 0);
    if (name == "disk_reserve_bytes") return whole(c.disk_reserve_bytes, 0);
    if (name == "max_db_bytes") return whole(c.max_db_bytes, 0);
    if (name == "store_ballast_bytes") return whole(c.store_ballast_bytes, 0);
    if (name == "body_limit") return whole(c.body_limit, 1);
    if (name == "max_import_bytes") return whole(c.max_import_bytes, 1);
    if (name == "ws_queue_bytes") return whole(c.ws_queue_bytes, 1);
    if (name == "ws_max_queue_bytes") return whole(c.ws_max_queue_bytes, 1);
    if (name == "max_connections_per_client") return whole(c.max_connections_per_client, 1);
    if (name == "header_timeout_s") return whole(c.header_timeout_s, 1);
    if (name == "min_realtime_dt_s") {
        if (!(v > 0 && v < 1)) {
            why = "--limit min_realtime_dt_s must be in (0, 1) s";
            return false;
        }
        c.min_realtime_dt_s = v;
        return true;
    }
    why = "--limit: unknown limit \"" + name + "\"";
    return false;
}

// The longest first line a token file may have: a token is a few dozen characters; this bounds
// what is read from a file that is not one.
constexpr std::size_t kMaxTokenFileLine = 4096;

// Refuses a token file others could read or change, as ssh refuses such a private key: a mode
// with any group or other bit (chmod 600 fixes it), an owner that is neither this user nor
// root (that user could rewrite the token or chmod the file open again), a directory or a
// device. A pipe (--token-file /dev/stdin, <(...)) is fine when its mode is.
void check_token_file(int fd, const std::string& path) {
    struct stat st {};
    if (::fstat(fd, &st) != 0) throw std::runtime_error("--token-file \"" + path + "\": " + std::strerror(errno));
    if (!S_ISREG(st.st_mode) && !S_ISFIFO(st.st_mode))
        throw std::runtime_error("--token-file \"" + path + "\" is not a regular file (nor a pipe)");
    if ((st.st_mode & 077) != 0) {
        char mode[8];
        std::snprintf(mode, sizeof mode, "%04o", static_cast<unsigned>(st.st_mode & 07777));
        throw std::runtime_error("--token-file \"" + path + "\" is " +
                                 ((st.st_mode & 044) != 0 ? "readable" : "accessible") + " by group/others (mode " +
                                 mode + "); chmod 600 " + path);
    }
    if (st.st_uid != ::geteuid() && st.st_uid != 0)
        throw std::runtime_error("--token-file \"" + path + "\" belongs to another user (uid " +
                                 std::to_string(st.st_uid) +
                                 "), who could change the token; it must be yours or root's");
}

// Closes the descriptor it holds when it goes.
struct FdCloser {
    int fd;
    ~FdCloser() { ::close(fd); }
};

// The token file's first line, without its line end; throws with the reason.
std::string read_token_file(const std::string& path) {
    // O_NONBLOCK only for the open: a FIFO with no writer yet does not hang it.
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NOCTTY | O_NONBLOCK);
    if (fd < 0) throw std::runtime_error("--token-file \"" + path + "\" cannot be read: " + std::strerror(errno));
    const FdCloser closer{fd};
    check_token_file(fd, path);
    ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) & ~O_NONBLOCK);
    std::string token;
    char c = 0;
    ssize_t n = 0;
    while ((n = ::read(fd, &c, 1)) == 1 && c != '\n') {
        if (token.size() == kMaxTokenFileLine)
            throw std::runtime_error("--token-file \"" + path + "\": the first line is longer than " +
                                     std::to_string(kMaxTokenFileLine) + " bytes; it should hold the token alone");
        token += c;
    }
    if (n < 0) throw std::runtime_error("--token-file \"" + path + "\" cannot be read: " + std::strerror(errno));
    while (!token.empty() && (token.back() == '\r' || token.back() == ' ' || token.back() == '\t')) token.pop_back();
    if (token.empty()) throw std::runtime_error("--token-file \"" + path + "\" has an empty first line");
    return token;
}

// What the serve command says about itself: a log line (stderr), and the same plain line on
// stdout, which is the command's output: scripts and the tests read the address there,
// whatever the log level.
void say(const std::string& message) {
    log::info("serve", message);
    std::cout << "fulcrum serve: " << message << std::endl;
}

// The backstop of a stop: armed at the signal, it ends the process (status 1) when the stop
// has not finished by the deadline, whatever hangs (a store write, a thread that does not
// join), saying once what it abandons. The store marks what was left running interrupted at
// the next start; the file lock goes with the process.
class ShutdownDeadline {
public:
    ShutdownDeadline() = default;
    ShutdownDeadline(const ShutdownDeadline&) = delete;
    ShutdownDeadline& operator=(const ShutdownDeadline&) = delete;
    ~ShutdownDeadline() {
        {
            std::lock_guard<std::mutex> lock(mutex_);
            done_ = true;
        }
        cv_.notify_all();
        if (thread_.joinable()) thread_.join();
    }
    void arm(std::chrono::steady_clock::duration after) {
        const auto until = std::chrono::steady_clock::now() + after;
        thread_ = std::thread([this, until, after] {
            std::unique_lock<std::mutex> lock(mutex_);
            if (cv_.wait_until(lock, until, [this] { return done_; })) return;
            const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(after).count();
            log::error("serve", "the stop did not finish within " + std::to_string(ms) + " ms of the signal: " +
                                    "abandoning " + phase_.load() + "; exiting now (status 1), the next start marks " +
                                    "anything left running interrupted");
            std::cout.flush();
            ::_exit(1);
        });
    }
    // What the stop is doing now, for the deadline's message (a string literal).
    void phase(const char* what) { phase_ = what; }

private:
    std::mutex mutex_;
    std::condition_variable cv_;
    bool done_ = false;
    std::atomic<const char*> phase_{"the stop"};
    std::thread thread_;
};

// A stop ends within this of the signal, a second before a supervisor's usual 5 s.
constexpr auto kStopDeadline = std::chrono::seconds(4);

}  // namespace

int set_log_level(const char* value) {
    try {
        log::set_level(log::parse_level(value));
        return 0;
    } catch (const std::invalid_argument& e) {
        return print_error(std::string("--log-level: ") + e.what(), "--log-level", "value", 2);
    }
}

int serve_command(int argc, char** argv) {
    server::Config config;
#ifdef FULCRUM_WEB_DIR
    config.web_root = FULCRUM_WEB_DIR;
#endif
    log::set_level(log::Level::info);  // a server says what it does: one line per request
    if (const char* env = std::getenv("FULCRUM_TOKEN"); env && *env) config.token = env;  // flags override
    for (int i = 2; i < argc; ++i) {
        const std::string a = argv[i];
        if (is_help_flag(a)) return print_usage(kServeUsage);
        const bool has_value = i + 1 < argc;
        if (!has_value && (a == "--host" || a == "--port" || a == "--db" || a == "--web" || a == "--token" ||
                           a == "--log-level" || a == "--token-file" || a == "--limit" || a == "--rig"))
            return print_error(std::string(a) + " needs a value; " + kServeUsage, a, "usage", 2);
        if (a == "--host") config.host = argv[++i];
        else if (a == "--db") config.db_path = argv[++i];
        else if (a == "--web") config.web_root = argv[++i];
        else if (a == "--token") config.token = argv[++i];
        else if (a == "--rig") {
            const std::string port = argv[++i];
            if (port.rfind("/dev/", 0) != 0 || port.size() > 200)
                return print_error(
                    "--rig \"" + port.substr(0, 200) + "\" must be a device path under /dev/, like /dev/ttyACM0",
                    "--rig", "usage", 2);
            config.serial_ports.push_back(port);
        } else if (a == "--token-file") {
            try {
                config.token = read_token_file(argv[++i]);
            } catch (const std::exception& e) {
                return print_error(e.what(), "--token-file", "usage", 2);
            }
        } else if (a == "--limit") {
            std::string why;
            if (!set_limit(config, argv[++i], why)) return print_error(why, "--limit", "usage", 2);
        } else if (a == "--log-level") {
            if (const int rc = set_log_level(argv[++i])) return rc;
        } else if (a == "--port") {
            const std::string v = argv[++i];
            std::size_t used = 0;
            long port = -1;
            try {
                port = std::stol(v, &used);
            } catch (const std::exception&) {
                used = 0;
            }
            if (used != v.size() || port < 0 || port > 65535)
                return print_error("--port \"" + v + "\" is not a port number (0-65535)", "--port", "usage", 2);
            config.port = static_cast<unsigned short>(port);
        } else {
            return print_error("unknown argument \"" + a + "\"; " + kServeUsage, a, "usage", 2);
        }
    }

    // Outlives the server and the lab below: their destructors (joining the identification
    // jobs, closing the store) are within the deadline too.
    ShutdownDeadline deadline;
    try {
        server::Server srv(config);
        // The run store and the runs API; a run left running by a crash is marked
        // interrupted here, with metrics from its stored samples.
        server::Lab lab(srv, config.db_path);
        // Signals are waited for on a small io_context of this thread's own; the server runs
        // its own pool. Registered before start(), so no signal falls between the two.
        boost::asio::io_context signals_ioc;
        boost::asio::signal_set signals(signals_ioc, SIGINT, SIGTERM);
        int received = 0;
        signals.async_wait([&](const boost::system::error_code& ec, int sig) {
            if (!ec) received = sig;
        });
        srv.start();
        say("listening on http://" +
            (config.host.find(':') != std::string::npos ? "[" + config.host + "]" : config.host) + ":" +
            std::to_string(srv.port()) + (config.token.empty() ? "" : " (bearer token required)") +
            (config.web_root.empty() ? "" : ", web root " + config.web_root));
        signals_ioc.run();
        deadline.arm(kStopDeadline);
        say("signal " + std::to_string(received) + ", stopping");
        // Running runs stop safely (input to zero) and are stored as stopped; identification
        // jobs end within a model substep and are stored as interrupted.
        deadline.phase("stopping the runs and identification jobs");
        lab.stop_all();
        deadline.phase("closing the server's connections");
        srv.stop();
        deadline.phase("joining the identification jobs and closing the store");
    } catch (const std::exception& e) {
        return print_error(e.what(), "", "serve", 2);
    }
    say("stopped");
    return 0;
}

}  // namespace fulcrum::cli
