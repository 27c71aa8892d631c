#include "server/websocket_session.hpp"

#include <boost/asio/dispatch.hpp>
#include <boost/asio/post.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <chrono>
#include <cstdio>
#include <deque>
#include <nlohmann/json.hpp>
#include <optional>

#include "core/log/logger.hpp"
#include "server/shared_state.hpp"

namespace fulcrum::server {
namespace {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace net = boost::asio;

class BeastWebSocketSession final : public WebSocketSession,
                                    public std::enable_shared_from_this<BeastWebSocketSession> {
public:
    BeastWebSocketSession(net::ip::tcp::socket socket, const Request& upgrade, WebSocketRoute route,
                          std::shared_ptr<SharedState> state, const WebSocketLimits& limits,
                          std::shared_ptr<ConnectionSlot> slot)
        : slot_(std::move(slot)),
          ws_(std::move(socket)),
          route_(std::move(route)),
          state_(std::move(state)),
          queue_limit_(limits.queue_bytes),
          close_limit_(limits.max_queue_bytes),
          request_id_(upgrade.id),
          path_(upgrade.path()) {}

    ~BeastWebSocketSession() override {
        if (joined_) state_->leave(route_.topic, this);
        if (joined_) log_end();
    }

    void start(http::request<http::string_body> upgrade, std::size_t message_limit) {
        ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
        ws_.set_option(websocket::stream_base::decorator(
            [](websocket::response_type& res) { res.set(http::field::server, "fulcrum"); }));
        ws_.read_message_max(message_limit);
        ws_.async_accept(upgrade, [self = shared_from_this()](beast::error_code ec) { self->on_accept(ec); });
    }

    net::any_io_executor executor() { return ws_.get_executor(); }

    void send(Frame frame) override {
        net::post(ws_.get_executor(),
                  [self = shared_from_this(), frame = std::move(frame)]() mutable { self->on_live(std::move(frame)); });
    }

    void close() override {
        net::post(ws_.get_executor(), [self = shared_from_this()] {
            self->closing_ = true;
            if (self->queue_.empty()) self->do_close();
        });
    }

private:
    std::shared_ptr<ConnectionSlot> slot_;  // released last: the connection counts until it closes

    void on_accept(beast::error_code ec) {
        if (ec) {
            log::warn("ws", path_ + ": handshake failed: " + ec.message(), {request_id_});
            return;
        }
        state_->join(route_.topic, shared_from_this());
        joined_ = true;
        started_ = std::chrono::steady_clock::now();
        log::info("ws", "GET " + path_ + " 101, joined topic " + route_.topic, {request_id_});
        replaying_ = static_cast<bool>(route_.replay);
        if (replaying_) next_row_ = 0;
        pump_replay();
        do_read();
    }

    // Pulls replay pieces while the queue is short, so a long run replays at the client's
    // pace with a few frames in memory, not the whole run.
    void pump_replay() {
        while (replaying_ && !close_sent_ && queue_.size() < 4) {
            ReplayPiece piece;
            // The store failed under us (a damaged chunk, ...): the client is told with an
            // error frame and the stream ends with close 1011, rather than waiting forever for
            // rows that will not come.
            try {
                piece = route_.replay(next_row_);
            } catch (const std::exception& e) {
                return fail_replay(e.what());
            } catch (...) {
                return fail_replay("a non-exception was thrown");
            }
            next_row_ = piece.next;
            for (auto& f : piece.frames) {
                if (f.kind == Frame::Kind::done) done_sent_ = true;
                enqueue(std::move(f));
            }
            if (piece.caught_up) {
                replaying_ = false;
                // The run ended while this client replayed: its done was held back.
                if (held_done_ && !done_sent_) on_live(std::move(*held_done_));
                held_done_.reset();
                if (done_sent_) closing_ = true;
            }
        }
        if (closing_ && queue_.empty()) do_close();
    }

    void fail_replay(const std::string& why) {
        log::warn("ws",
                  route_.topic + ": replay failed at row " + std::to_string(next_row_) +
                      ", stream ended with an error frame: " + why,
                  {request_id_});
        replaying_ = false;
        failed_ = true;
        closing_ = true;
        Frame f;
        f.text = std::make_shared<const std::string>(nlohmann::json{
            {"type", "error"},
            {"row", next_row_},
            {"error", "the stored samples could not be read from row " + std::to_string(next_row_) + ": " +
                          why}}.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace));
        enqueue(std::move(f));
        if (queue_.empty()) do_close();
    }

    // A frame broadcast on the topic (on the strand).
    void on_live(Frame f) {
        if (close_sent_ || failed_) return;
        switch (f.kind) {
            case Frame::Kind::done:
                if (done_sent_) return;
                if (replaying_) {
                    held_done_ = std::move(f);
                    return;
                }
                done_sent_ = true;
                enqueue(std::move(f));
                closing_ = true;  // a run's stream ends with done
                return;
            case Frame::Kind::samples:
                // While replaying, the store holds this frame and the replay will bring it; after,
                // only rows past what this client has.
                if (replaying_ || done_sent_ || (next_row_ >= 0 && f.end_index <= next_row_)) return;
                // Past the drop limit, or where the frame would take the queue past the close
                // limit: a samples frame is dropped, never the reason a client is closed.
                if (queued_bytes_ > queue_limit_ || queued_bytes_ + f.text->size() > close_limit_) {
                    if (dropped_total_ == 0)
                        log::info("ws",
                                  route_.topic + ": slow client, samples frames dropped from row " +
                                      std::to_string(f.first_index) + " (totals when it closes)",
                                  {request_id_});
                    ++dropped_frames_;
                    dropped_rows_ += f.end_index - f.first_index;
                    ++dropped_total_;
                    state_->note_dropped(route_.topic, 1);
                    return;
                }
                if (next_row_ >= 0) next_row_ = f.end_index;
                enqueue(std::move(f));
                return;
            case Frame::Kind::message: enqueue(std::move(f)); return;
        }
    }

    void enqueue(Frame f) {
        if (close_sent_) return;
        // Too slow a reader even for frames that cannot be dropped (a client that sends and
        // never reads what it is answered): end it rather than grow without bound. By bytes
        // as well as by count: 4,096 answers of 1 MiB were 4 GiB. A frame into an empty
        // queue always goes, so one frame larger than the cap is still sent.
        if (queue_.size() >= kMaxQueue) return drop_client(std::to_string(kMaxQueue) + " frames queued (kMaxQueue)");
        if (!queue_.empty() && queued_bytes_ + f.text->size() > close_limit_)
            return drop_client(std::to_string(queued_bytes_ + f.text->size()) + " bytes queued, over " +
                               std::to_string(close_limit_) + " (ws_max_queue_bytes)");
        if (dropped_frames_ > 0) {
            // Tell the client what it lost before it gets anything newer.
            const nlohmann::json notice = {{"type", "dropped"},
                                           {"frames", dropped_frames_},
                                           {"rows", dropped_rows_},
                                           {"resume_index", f.kind == Frame::Kind::samples ? f.first_index : next_row_},
                                           {"total_frames", dropped_total_}};
            dropped_frames_ = 0;
            dropped_rows_ = 0;
            push(std::make_shared<const std::string>(notice.dump()));
        }
        push(std::move(f.text));
    }

    void drop_client(const std::string& why) {
        log::warn("ws", route_.topic + ": too slow a reader, connection closed: " + why, {request_id_});
        set_end("too slow a reader: " + why + ", connection closed", true);
        // The front frame is the one being written: it lives until that write ends (aborted
        // by the close below).
        if (!queue_.empty()) queue_.erase(queue_.begin() + 1, queue_.end());
        queued_bytes_ = queue_.empty() ? 0 : queue_.front()->size();
        replaying_ = false;
        close_sent_ = true;  // queue nothing more; the pending read and write end with the socket
        beast::error_code ignored;
        ws_.next_layer().socket().close(ignored);
    }

    void push(std::shared_ptr<const std::string> text) {
        queued_bytes_ += text->size();
        queue_.push_back(std::move(text));
        if (queue_.size() == 1) do_write();  // otherwise on_write continues the queue
    }

    void do_read() {
        ws_.async_read(buffer_, [self = shared_from_this()](beast::error_code ec, std::size_t) { self->on_read(ec); });
    }

    void on_read(beast::error_code ec) {
        // Closed, timed out or a protocol error: the session ends here.
        if (ec == websocket::error::closed) return set_end("closed by the client", false);
        if (ec) return set_end("read: " + ec.message(), true);
        const bool text = ws_.got_text();
        std::string message = beast::buffers_to_string(buffer_.data());
        buffer_.consume(buffer_.size());
        if (text && route_.on_text) {
            // A handler fault ends nothing but this frame.
            try {
                route_.on_text(message, [this](std::string reply) {
                    Frame f;  // already on the strand
                    f.text = std::make_shared<const std::string>(std::move(reply));
                    enqueue(std::move(f));
                });
            } catch (const std::exception& e) {
                log::warn("ws", route_.topic + ": text frame handler failed, frame dropped: " + e.what(),
                          {request_id_});
            } catch (...) {
                log::warn("ws", route_.topic + ": text frame handler threw a non-exception, frame dropped",
                          {request_id_});
            }
        }
        do_read();
    }

    void do_write() {
        ws_.text(true);
        ws_.async_write(net::buffer(*queue_.front()),
                        [self = shared_from_this()](beast::error_code ec, std::size_t) { self->on_write(ec); });
    }

    void on_write(beast::error_code ec) {
        if (ec) {
            set_end("write failed: " + ec.message(), true);
            queue_.clear();
            queued_bytes_ = 0;
            replaying_ = false;
            close_sent_ = true;  // the connection is gone: queue nothing more
            return;
        }
        queued_bytes_ -= queue_.front()->size();
        queue_.pop_front();
        ++frames_sent_;
        if (!queue_.empty()) do_write();  // before refilling: a push into a non-empty queue starts no write
        if (replaying_ && queue_.size() < 2) pump_replay();
        if (queue_.empty() && closing_) do_close();
    }

    void do_close() {
        if (close_sent_ || !ws_.is_open()) return;
        close_sent_ = true;
        set_end(failed_      ? "closed after a replay error"
                : done_sent_ ? "closed after the run's done"
                             : "closed by the server",
                failed_);
        // Normal after a run's done; internal error after a failed replay; going away when the
        // server shuts down.
        const auto code = failed_      ? websocket::close_code::internal_error
                          : done_sent_ ? websocket::close_code::normal
                                       : websocket::close_code::going_away;
        ws_.async_close(code, [self = shared_from_this()](beast::error_code) {});
    }

    // The first reason the session ends is the one its last line gives.
    void set_end(std::string reason, bool fault) {
        if (!end_reason_.empty()) return;
        end_reason_ = std::move(reason);
        end_fault_ = fault;
    }

    // The session's last line (from the destructor: must not throw).
    void log_end() noexcept {
        const log::Level level = end_fault_ ? log::Level::warn : log::Level::info;
        if (!log::enabled(level)) return;
        try {
            const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - started_).count();
            char took[32];
            std::snprintf(took, sizeof took, "%.1f s", s);
            log::write(level, "ws",
                       path_ + " (topic " + route_.topic + ") ended, " +
                           (end_reason_.empty() ? std::string("server stopped") : end_reason_) + ": " +
                           std::to_string(frames_sent_) + " frames sent, " + std::to_string(dropped_total_) +
                           " samples frames dropped, " + took,
                       {request_id_});
        } catch (const std::exception& e) {
            log::error("ws", e.what(), {request_id_});  // out of memory: the line is lost
        }
    }

    websocket::stream<beast::tcp_stream> ws_;
    beast::flat_buffer buffer_;
    std::deque<std::shared_ptr<const std::string>> queue_;
    std::size_t queued_bytes_ = 0;
    WebSocketRoute route_;
    std::shared_ptr<SharedState> state_;
    std::size_t queue_limit_;   // samples frames are dropped past it
    std::size_t close_limit_;   // any frame past it closes the client
    bool failed_ = false;       // the replay failed: an error frame, then close 1011
    std::uint64_t request_id_;  // of the upgrade request, for the log lines
    std::string path_;          // of the upgrade request, without its query (?token=)
    std::chrono::steady_clock::time_point started_;
    std::string end_reason_;
    bool end_fault_ = false;
    std::int64_t frames_sent_ = 0;
    bool joined_ = false;
    bool closing_ = false;
    bool close_sent_ = false;
    bool replaying_ = false;
    bool done_sent_ = false;
    std::optional<Frame> held_done_;
    std::int64_t next_row_ = -1;  // the next row this client needs; -1: joined live, any
    std::int64_t dropped_frames_ = 0, dropped_rows_ = 0, dropped_total_ = 0;
};

}  // namespace

void run_websocket_session(net::ip::tcp::socket socket, const Request& upgrade, WebSocketRoute route,
                           std::shared_ptr<SharedState> state, WebSocketLimits limits,
                           std::shared_ptr<ConnectionSlot> slot) {
    http::request<http::string_body> req;
    req.method_string(upgrade.method);
    req.target(upgrade.target);
    req.version(11);
    for (const auto& [name, value] : upgrade.headers) req.insert(name, value);
    // A bounded kernel buffer: beyond it the session's own queue, with its drop policy, decides.
    beast::error_code ignored;
    socket.set_option(net::socket_base::send_buffer_size(256 * 1024), ignored);
    auto s = std::make_shared<BeastWebSocketSession>(std::move(socket), upgrade, std::move(route), std::move(state),
                                                     limits, std::move(slot));
    // The socket's executor is the session's strand: start there.
    net::dispatch(s->executor(), [s, req = std::move(req), limit = limits.message_bytes]() mutable {
        s->start(std::move(req), limit);
    });
}

}  // namespace fulcrum::server
