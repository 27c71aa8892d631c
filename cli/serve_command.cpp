#include "cli/serve_command.hpp"

#include <boost/asio/io_context.hpp>
#include <boost/asio/signal_set.hpp>
#include <csignal>
#include <exception>
#include <iostream>
#include <stdexcept>
#include <string>

#include "cli/output.hpp"
#include "core/log/logger.hpp"
#include "server/lab.hpp"
#include "server/server.hpp"

namespace fulcrum::cli {
namespace {

const char* const kServeUsage =
    "usage: fulcrum serve [--host 127.0.0.1] [--port 8080] [--db ./data/fulcrum.db] [--web DIR] [--token SECRET] "
    "[--log-level info]";

// What the serve command says about itself: a log line (stderr), and the same plain line on
// stdout, which is the command's output: scripts and the tests read the address there,
// whatever the log level.
void say(const std::string& message) {
    log::info("serve", message);
    std::cout << "fulcrum serve: " << message << std::endl;
}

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
    for (int i = 2; i < argc; ++i) {
        const std::string a = argv[i];
        const bool has_value = i + 1 < argc;
        if (!has_value &&
            (a == "--host" || a == "--port" || a == "--db" || a == "--web" || a == "--token" || a == "--log-level"))
            return print_error(std::string(a) + " needs a value; " + kServeUsage, a, "usage", 2);
        if (a == "--host") config.host = argv[++i];
        else if (a == "--db") config.db_path = argv[++i];
        else if (a == "--web") config.web_root = argv[++i];
        else if (a == "--token") config.token = argv[++i];
        else if (a == "--log-level") {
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
        say("signal " + std::to_string(received) + ", stopping");
        lab.stop_all();  // running runs stop safely (input to zero) and are stored as stopped
        srv.stop();
        say("stopped");
        return 0;
    } catch (const std::exception& e) {
        return print_error(e.what(), "", "serve", 2);
    }
}

}  // namespace fulcrum::cli
