#pragma once
// The JSON API of the lab server, independent of sockets: a function from an HTTP request
// (method, target, headers, body) to a response (status, content type, body or a streamed
// body, extra headers).
// http_session feeds it what Beast parsed; the tests call it directly too.
//
// Routes are a table of (method, path pattern, handler); a pattern segment "{name}" matches
// one non-empty path segment, percent-decoded, handed to the handler as params.at("name"):
//   router.add("GET", "/api/runs/{id}", [](const Request&, const Params& p) { ... });
// Dispatch order: the request-target (RFC 9112, 3.2): origin-form "/path?query"; absolute-form
// "http://host:port/path?query", answered as its path with its authority as the Host (the
// Host field is ignored then); "*" for OPTIONS only (204 with Allow); anything else, "api/runs"
// without its slash included, is a 400 {"field": "target", "kind": "target"}. One parse
// decides both whether the request is /api or /ws and which route it goes to -> Host header
// (without a token: only this server's loopback names, so a page
// that rebinds its DNS name to 127.0.0.1 is refused) -> bearer token (every /api and /ws
// request, when a token is configured) -> cross-site checks on state-changing requests (POST,
// PUT, PATCH, DELETE: an Origin that is not this server's, or Sec-Fetch-Site: cross-site, is a
// 403; a body that is not Content-Type: application/json is a 415, which a form or a no-cors
// fetch cannot send) -> route table (404 unknown path, 405 + Allow for a known path with another method) ->
// static files from the web root for any other GET. Handler exceptions become JSON errors:
// requests::RequestError / core::Error -> 400 {"error", "field", "kind"}, HttpError -> its
// status, anything else -> 500 (logged as an error with the request id, the only line the
// router writes; an HttpError of 500 or more is logged as a warning). The router never throws.
//
// Routes are added before the server starts; the table is read-only while it runs.
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace fulcrum::server {

struct Request {
    std::string method;                          // "GET", "POST", ...
    std::string target;                          // "/api/plants/seesaw?x=1"
    std::map<std::string, std::string> headers;  // names in lower case
    std::string body;
    std::uint64_t id = 0;  // the request id of its log lines; 0: none (a test's)

    // Header value by (any case) name, "" when absent.
    std::string header(const std::string& name) const;
    // The target without its query string: "/api/plants/seesaw". What log lines show (a
    // WebSocket's ?token= rides in the query).
    std::string path() const;
};

struct Response {
    int status = 200;
    std::string content_type = "application/json";
    std::string body;
    std::vector<std::pair<std::string, std::string>> headers;  // extra fields (Allow, ...)

    // A streamed body, for answers too big to hold in memory (the CSV of a run). When set,
    // `body` is ignored and http_session sends the answer with `Transfer-Encoding: chunked`
    // (no Content-Length; to an HTTP/1.0 client: no length, the connection closes at the end).
    // Contract:
    //   - http_session clears `out`, then calls stream(out) for each piece, one at a time, on
    //     the connection's strand; the next call comes only after the previous piece was
    //     written to the socket, so memory stays at one piece.
    //   - Each call appends the next piece of the body to `out`, at most about 64 KiB (a
    //     bigger piece still works: it is one HTTP chunk, held in memory until written), and
    //     returns true while more follows, false with (or after) the last piece. An empty
    //     piece is allowed (nothing is sent for it) but every call must make progress.
    //   - The first call runs before the status line goes out: if it throws, the client gets a
    //     500 JSON error instead. Once the header is sent the status cannot change, so a
    //     later throw ends the connection without the last chunk (the client sees a truncated
    //     body, never a complete-looking one).
    //   - HEAD: the header only (status, Transfer-Encoding: chunked); stream is never called.
    //   - It may outlive the handler call (captured state must be owned, by value or
    //     shared_ptr) and is dropped, unfinished, when the client goes away or the server stops.
    // The router itself never calls it; tests calling Router::handle() can.
    std::function<bool(std::string& out)> stream;
};

using Params = std::map<std::string, std::string>;
using Handler = std::function<Response(const Request&, const Params&)>;

// Throw from a handler for a non-2xx answer: {"error": message, "field": field, "kind": kind}.
struct HttpError {
    int status;
    std::string message;
    std::string field;
    std::string kind;
};

// One WebSocket text frame, with what a session needs to drop or order it without parsing it.
// A `samples` frame carries rows [first_index, end_index) of a run; a slow client may lose
// samples frames (counted), never a `message` or `done` frame.
struct Frame {
    enum class Kind { message, samples, done };
    std::shared_ptr<const std::string> text;
    Kind kind = Kind::message;
    std::int64_t first_index = 0, end_index = 0;
};

// What replay(from_row) hands a session: the next stored frames from row `from_row`, the row
// to ask for next, and whether it has reached the end of what is stored (then `frames` ends
// with the `done` frame when the run is over).
struct ReplayPiece {
    std::vector<Frame> frames;
    std::int64_t next = 0;
    bool caught_up = false;
};

// What a WebSocket route does with a session: the shared_state topic it joins ("run:<id>"
// for a run's sample stream), how to replay what came before it joined, and what to do with
// each text frame from the client (`reply` queues a frame to this client only, and only
// during the call; on_text runs on the session's strand). replay and on_text may be empty.
//
// With replay set, the session joins its topic, then pulls replay pieces (on its strand, one
// at a time, as its write queue empties) until caught_up; live samples frames that arrive
// meanwhile are skipped (they are in the store, so the replay brings them), and after it only
// rows past the replay's end go out. The client therefore sees every row once, in order.
struct WebSocketRoute {
    std::string topic;
    std::function<ReplayPiece(std::int64_t from_row)> replay;
    std::function<void(const std::string& text, const std::function<void(std::string)>& reply)> on_text;
};
using WebSocketHandler = std::function<WebSocketRoute(const Request&, const Params&)>;

// The answer to an upgrade request: `reject` set (401, 403, 404) or the route to run.
struct WebSocketDecision {
    std::optional<Response> reject;
    WebSocketRoute route;
};

// JSON body helpers shared by the handlers.
std::string json_body(const nlohmann::json& j);  // invalid UTF-8 replaced, never throws
Response json_response(int status, const nlohmann::json& j);
Response error_response(int status, const std::string& message, const std::string& field, const std::string& kind);
// Parses a request body: RequestError 400 (field "body") when it is not JSON or is nested
// deeper than max_depth (checked before anything walks it).
nlohmann::json parse_json_body(const std::string& body, std::size_t max_depth = 64);
// "%2e%2E" -> ".."; false for a malformed escape.
bool percent_decode(const std::string& in, std::string& out);
// Content type by file extension (html, js, css, json, png, svg, ...).
std::string content_type_for(const std::string& path);

struct RequestTarget;  // router.cpp's one parse of a request-target

class Router {
public:
    struct Options {
        std::string token;     // "" = no authentication
        std::string web_root;  // "" = no static files
        // Origins whose pages may upgrade to a WebSocket or change state ("http://127.0.0.1:8080").
        // With a token, an Origin equal to the request's own Host is accepted too (a lab PC
        // reached by its name); without one, Host must be in allowed_hosts.
        std::vector<std::string> allowed_origins;
        std::vector<std::string> allowed_hosts;  // lower-case Host values; empty: any
        std::string version = "0.1.0";
        std::size_t max_json_depth = 64;  // request bodies nested deeper are a 400
        std::size_t max_states = 50;      // states of a model given as matrices to /api/design
    };

    // With the built-in routes: /api/health, /api/plants, /api/plants/{id},
    // /api/plants/{id}/model, /api/design. (No WebSocket route: a test that needs an echo
    // adds its own.)
    explicit Router(Options options);

    // `heavy`: the handler may take long (design, preparing a run): the session runs it on the
    // server's worker pool, never on a network thread.
    void add(const std::string& method, const std::string& pattern, Handler handler, bool heavy = false);
    void add_websocket(const std::string& pattern, WebSocketHandler handler);
    void set_allowed_origins(std::vector<std::string> origins) { options_.allowed_origins = std::move(origins); }
    void set_allowed_hosts(std::vector<std::string> hosts) { options_.allowed_hosts = std::move(hosts); }
    // Fields GET /api/health adds to {"status", "version"} (the lab's store: "store": "ok" or
    // "read_only" with its reason); set before the server starts, called on every health check.
    void set_health_fields(std::function<nlohmann::json()> fields) { health_fields_ = std::move(fields); }
    // Whether the route `request` goes to was added heavy (answered off the network threads).
    bool is_heavy(const Request& request) const;
    // A route whose body may pass the server's body_limit (the import of a run's CSV): the
    // session reads a request's header first, then allows body_limit(request) bytes of body.
    // Throws std::logic_error when no route (method, pattern) was added.
    void set_body_limit(const std::string& method, const std::string& pattern, std::size_t max_body_bytes);
    // The body limit of the route `request` (its header read) goes to: its own, else `fallback`.
    std::size_t body_limit(const Request& request, std::size_t fallback) const;
    const Options& options() const { return options_; }

    // Never throws.
    Response handle(const Request& request) const;
    // For an upgrade request on /ws/...: token, Origin and route checks.
    WebSocketDecision websocket(const Request& request) const;

private:
    struct Route {
        std::string method;
        std::vector<std::string> pattern;  // segments
        Handler handler;
        bool heavy = false;
        std::size_t body_limit = 0;  // 0: the server's body_limit
    };
    struct WsRoute {
        std::vector<std::string> pattern;
        WebSocketHandler handler;
    };

    Response dispatch(const Request& request) const;
    Response dispatch(const Request& request, const RequestTarget& target) const;
    WebSocketDecision websocket(const Request& request, const RequestTarget& target) const;
    // OPTIONS * (RFC 9110, 9.3.7): 204 with the methods the route table has in Allow.
    Response server_options(const Request& request) const;
    Response serve_static(const Request& request, const std::string& path) const;
    bool authorized(const Request& request) const;
    // The Host / Origin / Content-Type checks of the header comment; an error answer or none.
    std::optional<Response> refuse_host(const Request& request) const;
    std::optional<Response> refuse_cross_site(const Request& request) const;
    bool origin_allowed(const Request& request, const std::string& origin) const;

    Options options_;
    std::function<nlohmann::json()> health_fields_;
    std::vector<Route> routes_;
    std::vector<WsRoute> ws_routes_;
};

}  // namespace fulcrum::server
