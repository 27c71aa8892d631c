#pragma once
// Accepts TCP connections on one endpoint, each onto a strand of its own, and starts an
// HttpSession for it. Past ServerContext::max_connections open connections, or past
// max_connections_per_client from the new one's address, a new one gets a short 503 and is
// closed. An accept that fails (out of file descriptors, ...) is retried
// after a pause that doubles from 10 ms to 1 s, so the loop never spins on EMFILE. Binding happens in the constructor
// (so port 0's ephemeral port is known before run()); a bind failure throws boost::system::system_error.
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/steady_timer.hpp>
#include <chrono>
#include <memory>
#include <string>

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
    void on_accept(boost::system::error_code ec, boost::asio::ip::tcp::socket socket);
    // Writes a 503 {"error": why, "kind": "busy"} and closes the socket.
    void refuse(boost::asio::ip::tcp::socket& socket, const std::string& why);
    // The counted refusals, once a connection is accepted again.
    void log_refusals();
    // The peer's address as text ("127.0.0.1"; an IPv4-mapped IPv6 address as IPv4).
    static std::string client_address(const boost::asio::ip::tcp::socket& socket);

    boost::asio::io_context& ioc_;
    boost::asio::ip::tcp::acceptor acceptor_;
    std::shared_ptr<const ServerContext> ctx_;
    unsigned short port_ = 0;
    boost::asio::steady_timer backoff_;
    std::chrono::milliseconds pause_{0};
    std::size_t refused_ = 0;               // connections refused over the cap since the last line about it
    std::size_t refused_client_ = 0;        // the same for a client's cap (max_connections_per_client)
    boost::system::error_code last_error_;  // of the last accept, on the acceptor's strand
};

}  // namespace fulcrum::server
