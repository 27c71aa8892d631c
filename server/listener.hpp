#pragma once
// Accepts TCP connections on one endpoint, each onto a strand of its own, and starts an
// HttpSession for it. Binding happens in the constructor (so port 0's ephemeral port is
// known before run()); a bind failure throws boost::system::system_error.
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <memory>

#include "server/http_session.hpp"

namespace fulcrum::server {

class Listener : public std::enable_shared_from_this<Listener> {
public:
    Listener(boost::asio::io_context& ioc, const boost::asio::ip::tcp::endpoint& endpoint);

    unsigned short port() const { return port_; }
    void run(std::shared_ptr<const ServerContext> context);
    // Thread-safe: closes the acceptor (posted to it), open sessions are not touched.
    void stop();

private:
    void do_accept();

    boost::asio::io_context& ioc_;
    boost::asio::ip::tcp::acceptor acceptor_;
    std::shared_ptr<const ServerContext> ctx_;
    unsigned short port_ = 0;
    boost::system::error_code last_error_;  // of the last accept, on the acceptor's strand
};

}  // namespace fulcrum::server
