#include "server/listener.hpp"

#include <boost/asio/post.hpp>
#include <boost/asio/strand.hpp>

#include "core/log/logger.hpp"

namespace fulcrum::server {

namespace net = boost::asio;

Listener::Listener(net::io_context& ioc, const net::ip::tcp::endpoint& endpoint) : ioc_(ioc), acceptor_(net::make_strand(ioc)) {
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
    acceptor_.async_accept(net::make_strand(ioc_), [self = shared_from_this()](boost::system::error_code ec,
                                                                               net::ip::tcp::socket socket) {
        if (ec == net::error::operation_aborted || !self->acceptor_.is_open()) return;
        if (!ec) {
            self->last_error_ = {};
            run_http_session(std::move(socket), self->ctx_);
        } else if (ec != self->last_error_) {
            // Other errors (too many open files, ...) skip this connection, never the
            // listener. They tend to repeat at once: one line until an accept succeeds.
            self->last_error_ = ec;
            log::warn("http", "accept failed, connection skipped: " + ec.message() +
                                  " (the same error again is not logged until an accept succeeds)");
        }
        self->do_accept();
    });
}

}  // namespace fulcrum::server
