#include "server/server.hpp"

// The one translation unit that compiles Asio's and Beast's non-template parts
// (BOOST_ASIO_SEPARATE_COMPILATION / BOOST_BEAST_SEPARATE_COMPILATION, set by
// server/CMakeLists.txt for everything that links fulcrum_server).
#include <boost/asio/impl/src.hpp>
#include <boost/beast/src.hpp>

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/address.hpp>
#include <boost/asio/thread_pool.hpp>
#include <stdexcept>
#include <thread>
#include <vector>

#include "core/log/logger.hpp"
#include "server/listener.hpp"

namespace fulcrum::server {

namespace net = boost::asio;

struct Server::Impl {
    Config config;
    std::shared_ptr<Router> router;
    std::shared_ptr<SharedState> state = std::make_shared<SharedState>();
    std::unique_ptr<net::io_context> ioc;
    std::unique_ptr<net::executor_work_guard<net::io_context::executor_type>> work;
    std::shared_ptr<Listener> acceptor;
    std::unique_ptr<net::thread_pool> workers;  // heavy requests (Router::is_heavy)
    std::vector<std::thread> threads;
    unsigned short port = 0;
    bool running = false;
};

Server::Server(Config config) : impl_(std::make_unique<Impl>()) {
    impl_->config = std::move(config);
    Router::Options options;
    options.token = impl_->config.token;
    options.web_root = impl_->config.web_root;
    options.max_json_depth = impl_->config.max_json_depth;
    options.max_states = impl_->config.max_states;
#ifdef FULCRUM_VERSION
    options.version = FULCRUM_VERSION;
#endif
    impl_->router = std::make_shared<Router>(std::move(options));
}

Server::~Server() { stop(); }

void Server::start() {
    Impl& s = *impl_;
    if (s.running) return;
    const std::string host = s.config.host == "localhost" ? "127.0.0.1" : s.config.host;
    boost::system::error_code ec;
    const net::ip::address address = net::ip::make_address(host, ec);
    if (ec)
        throw std::runtime_error("fulcrum serve: --host \"" + s.config.host +
                                 "\" is not an IP address (use 127.0.0.1, ::1, 0.0.0.0 or an interface address)");
    if (!address.is_loopback() && s.config.token.empty())
        throw std::runtime_error("fulcrum serve: refusing to listen on " + s.config.host +
                                 " without a token: anyone on the network could drive the rig. "
                                 "Pass --token SECRET (clients send \"Authorization: Bearer SECRET\"), "
                                 "or bind 127.0.0.1");

    if (s.config.ws_max_queue_bytes < s.config.ws_queue_bytes)
        throw std::runtime_error("fulcrum serve: ws_max_queue_bytes (" + std::to_string(s.config.ws_max_queue_bytes) +
                                 ") is under ws_queue_bytes (" + std::to_string(s.config.ws_queue_bytes) +
                                 "): a slow client would be closed instead of losing samples frames");

    s.ioc = std::make_unique<net::io_context>(static_cast<int>(s.config.threads ? s.config.threads : 1));
    try {
        s.acceptor = std::make_shared<Listener>(*s.ioc, net::ip::tcp::endpoint(address, s.config.port));
    } catch (const boost::system::system_error& e) {
        s.ioc.reset();
        throw std::runtime_error("fulcrum serve: cannot listen on " + s.config.host + ":" +
                                 std::to_string(s.config.port) + ": " + e.code().message());
    }
    s.port = s.acceptor->port();

    // WebSocket upgrades from a browser must come from pages this server served.
    const std::string shown = address.is_v6() ? "[" + host + "]" : host;
    std::vector<std::string> origins{"http://" + shown + ":" + std::to_string(s.port)};
    if (address.is_loopback()) {
        for (const char* alias : {"localhost", "127.0.0.1", "[::1]"})
            origins.push_back(std::string("http://") + alias + ":" + std::to_string(s.port));
    }
    s.router->set_allowed_origins(std::move(origins));
    // Without a token, the Host header must name this server on loopback (DNS rebinding).
    if (address.is_loopback() && s.config.token.empty()) {
        std::vector<std::string> hosts;
        for (const char* alias : {"localhost", "127.0.0.1", "[::1]"}) {
            hosts.push_back(std::string(alias) + ":" + std::to_string(s.port));
            if (s.port == 80) hosts.push_back(alias);
        }
        s.router->set_allowed_hosts(std::move(hosts));
    }

    auto ctx = std::make_shared<ServerContext>();
    ctx->router = s.router;
    ctx->state = s.state;
    ctx->body_limit = s.config.body_limit;
    ctx->ws_queue_bytes = s.config.ws_queue_bytes;
    ctx->ws_max_queue_bytes = s.config.ws_max_queue_bytes;
    ctx->header_timeout_s = s.config.header_timeout_s;
    ctx->max_connections = s.config.max_connections;
    ctx->max_connections_per_client = s.config.max_connections_per_client;
    ctx->max_queued_heavy = s.config.max_queued_heavy;
    s.workers = std::make_unique<net::thread_pool>(s.config.worker_threads ? s.config.worker_threads : 1);
    ctx->workers = s.workers.get();
    s.acceptor->run(ctx);

    s.work = std::make_unique<net::executor_work_guard<net::io_context::executor_type>>(s.ioc->get_executor());
    for (std::size_t i = 0; i < (s.config.threads ? s.config.threads : 1); ++i)
        s.threads.emplace_back([ioc = s.ioc.get()] {
            for (;;) {
                try {
                    ioc->run();
                    return;
                } catch (const std::exception& e) {
                    // A handler that throws must not take the pool down; keep serving.
                    log::error("server", std::string("a handler threw, the thread goes on serving: ") + e.what());
                } catch (...) {
                    log::error("server", "a handler threw a non-exception, the thread goes on serving");
                }
            }
        });
    s.running = true;
}

void Server::stop() {
    Impl& s = *impl_;
    if (!s.running) return;
    s.running = false;
    s.work.reset();
    // Heavy handlers first: none starts any more, a running one finishes and posts its answer
    // to the io_context, which still exists (and drops it below).
    s.workers->stop();
    s.workers->join();
    s.ioc->stop();
    for (auto& t : s.threads) t.join();
    s.threads.clear();
    // Destroying the io_context destroys the pending handlers, hence the sessions and
    // their sockets: every connection is closed when stop() returns.
    s.acceptor.reset();
    s.ioc.reset();
    s.workers.reset();
}

unsigned short Server::port() const { return impl_->port; }
const Config& Server::config() const { return impl_->config; }
Router& Server::router() { return *impl_->router; }
SharedState& Server::state() { return *impl_->state; }
std::shared_ptr<SharedState> Server::state_ptr() { return impl_->state; }

}  // namespace fulcrum::server
