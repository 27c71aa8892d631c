#include "server/listener.hpp"

#include <algorithm>
#include <boost/asio/post.hpp>
#include <boost/asio/strand.hpp>
#include <string>

#include "core/log/logger.hpp"

namespace fulcrum::server {

namespace net = boost::asio;

Listener::Listener(net::io_context& ioc, const net::ip::tcp::endpoint& endpoint)
    : ioc_(ioc), acceptor_(net::make_strand(ioc)), backoff_(acceptor_.get_executor()) {
    acceptor_.open(endpoint.protocol());
    acceptor_.set_option(net::socket_base::reuse_address(true));
    acceptor_.bind(endpoint);
    acceptor_.listen(net::socket_base::max_listen_connections);
    port_ = acceptor_.local_endpoint().port();
}

void Listener::run(std::shared_ptr<const ServerContext> context) {
    ctx_ = std::move(context);
    net::post(acceptor_.get_executor(), [self = shared_from_this()] { self->do_accept(); });
}

void Listener::stop() {
    net::post(acceptor_.get_executor(), [self = shared_from_this()] {
        boost::system::error_code ignored;
        self->acceptor_.close(ignored);
    });
}

void Listener::do_accept() {
    acceptor_.async_accept(net::make_strand(ioc_),
                           [self = shared_from_this()](boost::system::error_code ec, net::ip::tcp::socket socket) {
                               self->on_accept(ec, std::move(socket));
                           });
}

void Listener::on_accept(boost::system::error_code ec, net::ip::tcp::socket socket) {
    if (ec == net::error::operation_aborted || !acceptor_.is_open()) return;
    if (ec) {
        // Out of file descriptors (EMFILE, ENFILE), out of buffers, ...: the pending
        // connection stays in the backlog, so accepting again at once fails again at once.
        // Wait, doubling the pause, and say so once until an accept succeeds.
        if (ec != last_error_)
            log::warn("http", "accept failed: " + ec.message() +
                                  "; retrying after a pause (up to 1 s), the same error "
                                  "is not logged again until an accept succeeds");
        last_error_ = ec;
        pause_ = std::min<std::chrono::milliseconds>(std::chrono::milliseconds(1000),
                                                     pause_.count() ? pause_ * 2 : std::chrono::milliseconds(10));
        backoff_.expires_after(pause_);
        backoff_.async_wait([self = shared_from_this()](boost::system::error_code wait_ec) {
            if (!wait_ec) self->do_accept();
        });
        return;
    }
    last_error_ = {};
    pause_ = std::chrono::milliseconds(0);
    if (ctx_->connections->load() >= ctx_->max_connections) {
        if (refused_++ == 0)
            log::warn("http", "connection refused: " + std::to_string(ctx_->max_connections) +
                                  " connections are open (max_connections); further refusals are counted");
        refuse(socket, "too many open connections (limit max_connections)");
        return do_accept();
    }
    // One client's share: an attacker holding connections open (slowloris) cannot take the
    // others' (a class behind one NAT shares an address, hence a share and not one or two).
    const std::string address = client_address(socket);
    if (!ctx_->clients->try_add(address, ctx_->max_connections_per_client)) {
        if (refused_client_++ == 0)
            log::warn("http", "connection refused: " + address + " has " +
                                  std::to_string(ctx_->max_connections_per_client) +
                                  " connections open (max_connections_per_client); further refusals are counted");
        refuse(socket, "too many open connections from your address (limit max_connections_per_client)");
        return do_accept();
    }
    log_refusals();
    run_http_session(std::move(socket), ctx_,
                     std::make_shared<ConnectionSlot>(ctx_->connections, ctx_->clients, address));
    do_accept();
}

void Listener::log_refusals() {
    if (refused_ > 0)
        log::warn("http", std::to_string(refused_) + " connections were refused over the limit of " +
                              std::to_string(ctx_->max_connections) + " (max_connections)");
    if (refused_client_ > 0)
        log::warn("http", std::to_string(refused_client_) + " connections were refused over a client's limit of " +
                              std::to_string(ctx_->max_connections_per_client) + " (max_connections_per_client)");
    refused_ = refused_client_ = 0;
}

std::string Listener::client_address(const net::ip::tcp::socket& socket) {
    boost::system::error_code ec;
    const auto endpoint = socket.remote_endpoint(ec);
    if (ec) return "unknown";  // gone already: its session ends at its first read
    auto address = endpoint.address();
    // A dual-stack socket sees an IPv4 client as ::ffff:a.b.c.d: the same client either way.
    if (address.is_v6() && address.to_v6().is_v4_mapped())
        address = net::ip::make_address_v4(net::ip::v4_mapped, address.to_v6());
    return address.to_string();
}

void Listener::refuse(net::ip::tcp::socket& socket, const std::string& why) {
    // A fixed answer written without waiting (it fits any socket buffer), then closed: the
    // client learns why, and the server holds nothing for it.
    const std::string body = "{\"error\":\"" + why + "\",\"field\":\"\",\"kind\":\"busy\"}";
    const std::string answer =
        "HTTP/1.1 503 Service Unavailable\r\nContent-Type: application/json\r\nConnection: close\r\n"
        "Retry-After: 1\r\nContent-Length: " +
        std::to_string(body.size()) + "\r\n\r\n" + body;
    boost::system::error_code ignored;
    socket.non_blocking(true, ignored);
    socket.write_some(net::buffer(answer), ignored);
    socket.shutdown(net::ip::tcp::socket::shutdown_both, ignored);
    socket.close(ignored);
}

}  // namespace fulcrum::server
