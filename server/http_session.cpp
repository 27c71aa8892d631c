#include "server/http_session.hpp"

#include <array>
#include <atomic>
#include <boost/asio/dispatch.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket/rfc6455.hpp>
#include <chrono>
#include <cstdio>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <string_view>

#include "core/log/logger.hpp"
#include "server/websocket_session.hpp"

namespace fulcrum::server {
namespace {

namespace beast = boost::beast;
namespace http = beast::http;
namespace net = boost::asio;

// Request ids count the requests of this process from 1 (0 means "none" in log::Context).
std::uint64_t next_request_id() {
    static std::atomic<std::uint64_t> last{0};
    return last.fetch_add(1, std::memory_order_relaxed) + 1;
}

class HttpSession : public std::enable_shared_from_this<HttpSession> {
public:
    HttpSession(net::ip::tcp::socket socket, std::shared_ptr<const ServerContext> ctx,
                std::shared_ptr<ConnectionSlot> slot)
        : stream_(std::move(socket)), ctx_(std::move(ctx)), slot_(std::move(slot)) {}

    // A request still in flight when the server stops still gets its line: only then is a
    // session destroyed with a handler pending (the io_context drops them unrun); the client
    // has often read the whole answer by then.
    ~HttpSession() { end_request(log::Level::info, "server stopped before the write completed"); }

    void run() {
        net::dispatch(stream_.get_executor(), [self = shared_from_this()] { self->do_read(); });
    }

private:
    // The header first, under its own deadline (a client that trickles it a byte at a time
    // holds a connection for header_timeout_s at most; an idle keep-alive connection closes
    // after as long), then the body, whose limit depends on the route the header names.
    void do_read() {
        parser_.emplace();
        // No limit yet: Beast checks a Content-Length against it while parsing the header,
        // before the route is known; on_header checks it against the route's own. (Not
        // boost::none: Beast 1.74 compares the length with the optional, and every length is
        // more than none.)
        parser_->body_limit(std::numeric_limits<std::uint64_t>::max());
        body_limit_ = ctx_->body_limit;
        reading_header_ = true;
        stream_.expires_after(std::chrono::seconds(ctx_->header_timeout_s));
        http::async_read_header(
            stream_, buffer_, *parser_,
            [self = shared_from_this()](beast::error_code ec, std::size_t) { self->on_header(ec); });
    }

    void on_header(beast::error_code ec) {
        if (ec) return on_read(ec);
        reading_header_ = false;
        const auto& msg = parser_->get();
        Request probe;
        probe.method = std::string(msg.method_string());
        probe.target = std::string(msg.target());
        body_limit_ = ctx_->router->body_limit(probe, ctx_->body_limit);
        if (const auto length = parser_->content_length(); length && *length > body_limit_)
            return on_read(http::error::body_limit);
        parser_->body_limit(body_limit_);
        if (parser_->is_done()) return on_read({});
        stream_.expires_after(std::chrono::seconds(ctx_->read_timeout_s));
        http::async_read(stream_, buffer_, *parser_,
                         [self = shared_from_this()](beast::error_code ec, std::size_t) { self->on_read(ec); });
    }

    void on_read(beast::error_code ec) {
        if (ec == http::error::end_of_stream || ec == net::error::eof) return do_shutdown();
        if (ec == http::error::body_limit) {
            begin_request();
            return send_error(413, "request body over the limit of " + std::to_string(body_limit_) + " bytes", "body",
                              "too_large");
        }
        if (ec == beast::error::timeout || ec == net::error::operation_aborted || ec == net::error::connection_reset) {
            // Between requests this is an idle keep-alive connection ending: normal. Within
            // one, the client is gone with its request unanswered, or too slow to send its
            // header (slowloris: the deadline is what frees the connection).
            if (parser_->got_some()) {
                begin_request();
                end_request(log::Level::warn, ec == beast::error::timeout && reading_header_
                                                  ? "request header not complete within " +
                                                        std::to_string(ctx_->header_timeout_s) +
                                                        " s (header_timeout_s), connection closed"
                                                  : "client went away before its request was read: " + ec.message());
            }
            return;
        }
        if (ec) {
            begin_request();
            return send_error(400, std::string("malformed HTTP request: ") + ec.message(), "request", "http");
        }

        begin_request();
        try {
            auto& msg = parser_->get();
            Request req;
            req.method = std::string(msg.method_string());
            req.target = std::string(msg.target());
            req.id = current_.id;
            for (const auto& f : msg) {
                std::string name(f.name_string());
                for (auto& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
                auto& slot = req.headers[name];
                slot = slot.empty() ? std::string(f.value()) : slot + ", " + std::string(f.value());
            }
            keep_alive_ = msg.keep_alive();
            version_ = msg.version();

            if (beast::websocket::is_upgrade(msg)) {
                WebSocketDecision d = ctx_->router->websocket(req);
                if (d.reject) {
                    keep_alive_ = false;
                    return write(*d.reject, false);
                }
                stream_.expires_never();
                run_websocket_session(stream_.release_socket(), req, std::move(d.route), ctx_->state,
                                      {ctx_->body_limit, ctx_->ws_queue_bytes, ctx_->ws_max_queue_bytes},
                                      std::move(slot_));
                current_.id = 0;  // the WebSocket session logs the rest under the same id
                return;
            }
            req.body = std::move(msg.body());
            const bool head = req.method == "HEAD";
            if (ctx_->workers && ctx_->router->is_heavy(req)) return run_heavy(std::move(req), head);
            Response res = ctx_->router->handle(req);
            if (res.stream) return start_stream(std::move(res), head);
            return write(res, head);
        } catch (const std::exception& e) {
            // The router never throws: this is the session's own copying or the WebSocket
            // hand-over failing (out of memory, too many open files, ...).
            log::error("http", current_.method + " " + current_.path + ": internal error, answered 500: " + e.what(),
                       {current_.id});
            keep_alive_ = false;
            return write(error_response(500, std::string("internal error: ") + e.what(), "", "internal"), false);
        } catch (...) {
            log::error("http", current_.method + " " + current_.path + ": non-exception thrown, answered 500",
                       {current_.id});
            keep_alive_ = false;
            return write(error_response(500, "internal error", "", "internal"), false);
        }
    }

    // A heavy request (design, a new run) is answered on the worker pool, so the network
    // threads go on serving; a full queue is a 503 at once.
    void run_heavy(Request req, bool head) {
        if (ctx_->heavy_pending->fetch_add(1) >= ctx_->max_queued_heavy) {
            --*ctx_->heavy_pending;
            return write(error_response(503,
                                        "the server is busy: " + std::to_string(ctx_->max_queued_heavy) +
                                            " requests are waiting for design or run preparation "
                                            "(limit max_queued_heavy); try again shortly",
                                        "", "busy"),
                         head);
        }
        net::post(*ctx_->workers, [self = shared_from_this(), req = std::move(req), head]() mutable {
            Response res = self->ctx_->router->handle(req);  // never throws
            --*self->ctx_->heavy_pending;
            net::post(self->stream_.get_executor(), [self, res = std::move(res), head]() mutable {
                if (res.stream) return self->start_stream(std::move(res), head);
                self->write(res, head);
            });
        });
    }

    // A new request id for what the parser has (method and path once the request line is
    // read, even when a later part failed, "-" before), and the clock for its duration.
    void begin_request() {
        current_ = {};
        current_.id = next_request_id();
        current_.start = std::chrono::steady_clock::now();
        const auto& msg = parser_->get();
        const beast::string_view target = msg.target();
        current_.method = msg.method_string().empty() ? "-" : std::string(msg.method_string());
        current_.path = target.empty() ? "-" : std::string(target.substr(0, target.find('?')));  // ?token= stays out
    }

    // The one line a request ends with: "GET /api/runs 200 1234 bytes 3.2 ms", at info when
    // it was answered, at `level` with the reason when it failed. Once per request.
    void end_request(log::Level level = log::Level::info, std::string_view fault = {}) noexcept {
        if (current_.id == 0) return;
        const std::uint64_t id = current_.id;
        current_.id = 0;
        if (!log::enabled(level)) return;
        try {
            const double ms =
                std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - current_.start).count();
            char tail[64];
            std::snprintf(tail, sizeof tail, " bytes %.1f ms", ms);
            std::string line = current_.method + " " + current_.path + " " +
                               (current_.status ? std::to_string(current_.status) : std::string("-")) + " " +
                               std::to_string(current_.bytes) + tail;
            if (!fault.empty()) line.append(": ").append(fault);
            log::write(level, "http", line, {id});
        } catch (const std::exception& e) {
            // Out of memory: the line is lost, say so in a line that needs none.
            log::error("http", e.what(), {id});
        }
    }

    void send_error(int status, const std::string& message, const std::string& field, const std::string& kind) {
        keep_alive_ = false;
        drain_ = true;
        write(error_response(status, message, field, kind), false);
    }

    // Status line and header fields of every answer, buffered or streamed.
    template <class Body>
    void set_fields(http::response<Body>& res, const Response& r) const {
        res.version(version_ ? version_ : 11);
        res.result(static_cast<unsigned>(r.status));
        res.set(http::field::server, "fulcrum");
        res.set(http::field::content_type, r.content_type);
        res.set("X-Content-Type-Options", "nosniff");
        if (r.content_type.rfind("application/json", 0) == 0) res.set(http::field::cache_control, "no-store");
        for (const auto& [name, value] : r.headers) res.set(name, value);
        res.keep_alive(keep_alive_);
        // The next request's header must come within header_timeout_s: clients that read the
        // hint (node's fetch, ...) close an idle connection before the server does, so none
        // sends a request on a connection the server is closing.
        if (keep_alive_) res.set("Keep-Alive", "timeout=" + std::to_string(ctx_->header_timeout_s));
    }

    void write(const Response& r, bool head) {
        current_.status = r.status;
        current_.bytes = head ? 0 : r.body.size();
        res_ = {};
        set_fields(res_, r);
        if (head) {
            res_.content_length(r.body.size());
        } else {
            res_.body() = r.body;
            res_.prepare_payload();
        }
        http::async_write(stream_, res_,
                          [self = shared_from_this()](beast::error_code ec, std::size_t) { self->on_write(ec); });
    }

    // A Response with `stream` (router.hpp has the contract): the header through a serializer
    // of an empty body, then each piece as one HTTP chunk, then the last chunk. Only one piece
    // exists at a time: the next is asked for once the previous one is on the socket.
    void start_stream(Response r, bool head) {
        current_.status = r.status;
        current_.bytes = 0;
        stream_fn_ = std::move(r.stream);
        piece_.clear();
        more_ = false;
        if (!head) {
            // The first piece comes before the header, so a failing source can still be a 500.
            try {
                more_ = next_piece();
            } catch (const std::exception& e) {
                log::error("http",
                           current_.method + " " + current_.path +
                               ": streamed body failed before its header, answered 500: " + e.what(),
                           {current_.id});
                stream_fn_ = nullptr;
                keep_alive_ = false;
                return write(error_response(500, std::string("internal error: ") + e.what(), "", "internal"), false);
            } catch (...) {
                log::error("http",
                           current_.method + " " + current_.path +
                               ": streamed body threw a non-exception before its header, answered 500",
                           {current_.id});
                stream_fn_ = nullptr;
                keep_alive_ = false;
                return write(error_response(500, "internal error", "", "internal"), false);
            }
        }
        // HTTP/1.0 has no chunked encoding: there the end of the body is the end of the
        // connection.
        chunked_ = version_ >= 11;
        if (!chunked_) keep_alive_ = false;
        stream_res_.emplace();
        set_fields(*stream_res_, r);
        if (chunked_) stream_res_->chunked(true);
        stream_sr_.emplace(*stream_res_);
        // A deadline per write, not one for the whole body: a big download to a slow but
        // reading client goes on, a client that stops reading is dropped.
        stream_.expires_after(std::chrono::seconds(ctx_->read_timeout_s));
        http::async_write_header(
            stream_, *stream_sr_,
            [self = shared_from_this(), head](beast::error_code ec, std::size_t) { self->on_stream_header(ec, head); });
    }

    // Asks the source for the next non-empty piece (an empty chunk would end the body);
    // returns whether more follows. Throws what the source throws.
    bool next_piece() {
        bool more = true;
        do {
            piece_.clear();
            more = stream_fn_(piece_);
        } while (more && piece_.empty());
        return more;
    }

    void on_stream_header(beast::error_code ec, bool head) {
        stream_sr_.reset();
        stream_res_.reset();
        if (ec) return end_stream_early(log::Level::warn, "writing the header failed: " + ec.message());
        if (head) {
            stream_fn_ = nullptr;
            return on_write(ec);
        }
        write_piece();
    }

    void write_piece() {
        if (piece_.empty()) return write_last_chunk();  // the source ended with an empty piece
        stream_.expires_after(std::chrono::seconds(ctx_->read_timeout_s));
        auto done = [self = shared_from_this()](beast::error_code ec, std::size_t) { self->on_piece(ec); };
        if (chunked_) net::async_write(stream_, http::make_chunk(net::buffer(piece_)), std::move(done));
        else net::async_write(stream_, net::buffer(piece_), std::move(done));
    }

    void on_piece(beast::error_code ec) {
        if (ec) return end_stream_early(log::Level::warn, "write failed, body cut: " + ec.message());
        current_.bytes += piece_.size();
        if (!more_) return write_last_chunk();
        // The 200 and part of the body are out: all that is left is to not end the body
        // properly, so the client cannot take the truncated data for the whole.
        try {
            more_ = next_piece();
        } catch (const std::exception& e) {
            return end_stream_early(log::Level::error, std::string("streamed body failed, body cut: ") + e.what());
        } catch (...) {
            return end_stream_early(log::Level::error, "streamed body threw a non-exception, body cut");
        }
        write_piece();
    }

    void write_last_chunk() {
        stream_fn_ = nullptr;
        piece_.clear();
        piece_.shrink_to_fit();  // a kept-alive connection should not hold the last piece
        if (!chunked_) return on_write({});
        stream_.expires_after(std::chrono::seconds(ctx_->read_timeout_s));
        net::async_write(stream_, http::make_chunk_last(),
                         [self = shared_from_this()](beast::error_code ec, std::size_t) { self->on_write(ec); });
    }

    void end_stream_early(log::Level level, std::string_view fault) {
        end_request(level, fault);
        stream_fn_ = nullptr;
        piece_.clear();
        piece_.shrink_to_fit();
        stream_.close();
    }

    void on_write(beast::error_code ec) {
        if (ec) return end_request(log::Level::warn, "write failed: " + ec.message());
        end_request();
        if (drain_) return do_drain();
        if (!keep_alive_) return do_shutdown();
        do_read();
    }

    // After refusing a request whose body is still on its way (413): stop sending, read and
    // drop what the client sends for a few seconds, so its write completes and it reads our
    // answer instead of a connection reset.
    void do_drain() {
        beast::error_code ignored;
        stream_.socket().shutdown(net::ip::tcp::socket::shutdown_send, ignored);
        stream_.expires_after(std::chrono::seconds(5));
        read_drain();
    }

    void read_drain() {
        stream_.async_read_some(net::buffer(scratch_),
                                [self = shared_from_this()](beast::error_code ec, std::size_t n) {
                                    self->drained_ += n;
                                    if (ec || self->drained_ > 64u * ctx_limit(self->ctx_->body_limit)) {
                                        beast::error_code ignored;
                                        self->stream_.socket().close(ignored);
                                        return;
                                    }
                                    self->read_drain();
                                });
    }

    static std::size_t ctx_limit(std::size_t limit) { return limit ? limit : 1; }

    void do_shutdown() {
        beast::error_code ignored;
        stream_.socket().shutdown(net::ip::tcp::socket::shutdown_send, ignored);
    }

    beast::tcp_stream stream_;
    beast::flat_buffer buffer_;
    std::shared_ptr<const ServerContext> ctx_;
    std::shared_ptr<ConnectionSlot> slot_;
    std::optional<http::request_parser<http::string_body>> parser_;
    http::response<http::string_body> res_;
    // A streamed answer (start_stream): header message and its serializer, while the header
    // is written; the source and its current piece until the last chunk.
    std::optional<http::response<http::empty_body>> stream_res_;
    std::optional<http::response_serializer<http::empty_body>> stream_sr_;
    std::function<bool(std::string&)> stream_fn_;
    std::string piece_;
    bool more_ = false;
    bool chunked_ = true;
    std::array<char, 16384> scratch_{};
    std::size_t drained_ = 0;
    std::size_t body_limit_ = 0;   // of the request being read: its route's (Router::body_limit)
    bool reading_header_ = false;  // under header_timeout_s, not yet read_timeout_s
    unsigned version_ = 11;
    bool keep_alive_ = true;
    bool drain_ = false;
    // The request being answered, for its log line (end_request).
    struct Current {
        std::uint64_t id = 0;  // 0: none in flight
        std::string method, path;
        int status = 0;         // of the answer, once chosen
        std::size_t bytes = 0;  // of the body written
        std::chrono::steady_clock::time_point start;
    } current_;
};

}  // namespace

bool ClientConnections::try_add(const std::string& address, std::size_t limit) {
    std::lock_guard<std::mutex> lock(mutex_);
    std::size_t& n = open_[address];
    if (n >= limit) {
        if (n == 0) open_.erase(address);
        return false;
    }
    ++n;
    return true;
}

void ClientConnections::remove(const std::string& address) {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = open_.find(address);
    if (it == open_.end()) return;
    if (--it->second == 0) open_.erase(it);  // the map holds only addresses with connections
}

std::size_t ClientConnections::count(const std::string& address) const {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = open_.find(address);
    return it == open_.end() ? 0 : it->second;
}

void run_http_session(net::ip::tcp::socket socket, std::shared_ptr<const ServerContext> context,
                      std::shared_ptr<ConnectionSlot> slot) {
    std::make_shared<HttpSession>(std::move(socket), std::move(context), std::move(slot))->run();
}

}  // namespace fulcrum::server
