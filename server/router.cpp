#include "server/router.hpp"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "core/control/analysis.hpp"
#include "core/control/errors.hpp"
#include "core/log/logger.hpp"
#include "core/plants/plant.hpp"
#include "core/plants/plant_registry.hpp"
#include "requests/design.hpp"
#include "requests/json_io.hpp"
#include "requests/json_parse.hpp"
#include "requests/limits.hpp"
#include "requests/plant_request.hpp"

namespace fulcrum::server {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::string lower(std::string s) {
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return s;
}

std::vector<std::string> split_path(const std::string& path) {
    // "/api/plants/x" -> {"api", "plants", "x"}; "/" -> {""}.
    std::vector<std::string> out;
    std::size_t start = path.empty() || path[0] != '/' ? 0 : 1;
    while (true) {
        const std::size_t slash = path.find('/', start);
        out.push_back(path.substr(start, slash == std::string::npos ? std::string::npos : slash - start));
        if (slash == std::string::npos) break;
        start = slash + 1;
    }
    return out;
}

// Matches raw (still encoded) path segments against a pattern; params are decoded.
bool match(const std::vector<std::string>& pattern, const std::vector<std::string>& segments, Params& params) {
    if (pattern.size() != segments.size()) return false;
    Params found;
    for (std::size_t i = 0; i < pattern.size(); ++i) {
        const std::string& p = pattern[i];
        if (p.size() > 2 && p.front() == '{' && p.back() == '}') {
            std::string value;
            if (segments[i].empty() || !percent_decode(segments[i], value)) return false;
            found[p.substr(1, p.size() - 2)] = value;
        } else if (p != segments[i]) {
            return false;
        }
    }
    params = std::move(found);
    return true;
}

}  // namespace

// What a request-target names (RFC 9112, section 3.2). The one parse both the guard (is
// this /api or /ws, so token and CSRF checks apply) and the route table read: a target the
// two could read differently ("api/runs" once matched /api/runs past the token check) is
// refused here instead.
struct RequestTarget {
    enum class Form { origin, absolute, asterisk };
    Form form = Form::origin;
    std::string origin;     // "/path?query", the target in origin-form ("" for "*")
    std::string authority;  // absolute-form's "host:port" (lower case): it stands for Host
    std::string path;       // `origin` without its query
    std::vector<std::string> segments;
    std::string error;  // why the server does not answer this target; "" when it does
};

namespace {

RequestTarget parse_target(const std::string& target) {
    RequestTarget t;
    if (target == "*") {
        t.form = RequestTarget::Form::asterisk;
        return t;
    }
    std::string rest = target;
    if (lower(target.substr(0, 7)) == "http://") {
        // A proxy's form, which a server must accept: reduced to its path, its authority
        // checked as the Host (RFC 9112, 3.2.2: the Host field is then ignored).
        const std::size_t end = target.find_first_of("/?#", 7);
        t.form = RequestTarget::Form::absolute;
        t.authority = lower(target.substr(7, end == std::string::npos ? std::string::npos : end - 7));
        rest = end == std::string::npos ? "/" : target.substr(end);
        if (rest[0] != '/') rest = "/" + rest;  // "http://h?q", "http://h#f": the path is "/"
        if (t.authority.empty() || t.authority.find('@') != std::string::npos) {
            t.error = "the absolute-form target \"" + target + "\" needs an authority host[:port] without user info";
            return t;
        }
    } else if (target.empty() || target[0] != '/') {
        t.error =
            "a request-target must begin with '/' (origin-form), or be an absolute http:// URI, or '*' "
            "(OPTIONS only); got \"" +
            target + "\"";
        return t;
    }
    t.origin = rest;
    t.path = rest.substr(0, rest.find('?'));
    t.segments = split_path(t.path);
    return t;
}

// The guard's question: does the target go to /api or /ws, which need the token.
bool is_api(const RequestTarget& t) {
    return !t.segments.empty() && (t.segments.front() == "api" || t.segments.front() == "ws");
}

Response bad_target(const RequestTarget& t) { return error_response(400, t.error, "target", "target"); }

// A request with an absolute-form target as if it had come in origin-form: what handlers see
// (route_params reads the query from `target`), its authority as its Host.
Request as_origin_form(const Request& request, const RequestTarget& t) {
    Request r = request;
    r.target = t.origin;
    r.headers["host"] = t.authority;
    return r;
}

// Length-independent comparison, so the token cannot be guessed byte by byte from timings.
bool same_secret(const std::string& a, const std::string& b) {
    unsigned char diff = a.size() == b.size() ? 0 : 1;
    for (std::size_t i = 0; i < a.size(); ++i)
        diff |= static_cast<unsigned char>(a[i] ^ b[i % (b.empty() ? 1 : b.size())]);
    return diff == 0 && !b.empty();
}

std::string query_param(const std::string& target, const std::string& name) {
    const std::size_t q = target.find('?');
    if (q == std::string::npos) return "";
    std::istringstream in(target.substr(q + 1));
    std::string pair;
    while (std::getline(in, pair, '&')) {
        const std::size_t eq = pair.find('=');
        if (pair.substr(0, eq) != name) continue;
        std::string value;
        if (eq != std::string::npos && percent_decode(pair.substr(eq + 1), value)) return value;
        return "";
    }
    return "";
}

// A handler's own 5xx (503 store unavailable, ...): an answer, but a fault worth a line.
void log_http_error(const Request& request, const HttpError& e) {
    log::warn("router",
              request.method + " " + request.path() + ": answered " + std::to_string(e.status) + ": " + e.message,
              {request.id});
}

}  // namespace

// ---- helpers --------------------------------------------------------------------------

std::string Request::header(const std::string& name) const {
    const auto it = headers.find(lower(name));
    return it == headers.end() ? std::string() : it->second;
}

std::string Request::path() const { return target.substr(0, target.find('?')); }

std::string json_body(const nlohmann::json& j) { return j.dump(-1, ' ', false, json::error_handler_t::replace); }

Response json_response(int status, const nlohmann::json& j) {
    Response r;
    r.status = status;
    r.body = json_body(j);
    return r;
}

Response error_response(int status, const std::string& message, const std::string& field, const std::string& kind) {
    return json_response(status, {{"error", message}, {"field", field}, {"kind", kind}});
}

nlohmann::json parse_json_body(const std::string& body, std::size_t max_depth) {
    // Depth first: a 100,000-deep array is refused before anything recursive walks it.
    return requests::parse_request_json(body, max_depth);
}

bool percent_decode(const std::string& in, std::string& out) {
    out.clear();
    out.reserve(in.size());
    auto hex = [](char c) -> int {
        if (c >= '0' && c <= '9') return c - '0';
        if (c >= 'a' && c <= 'f') return c - 'a' + 10;
        if (c >= 'A' && c <= 'F') return c - 'A' + 10;
        return -1;
    };
    for (std::size_t i = 0; i < in.size(); ++i) {
        if (in[i] != '%') {
            out.push_back(in[i]);
            continue;
        }
        if (i + 2 >= in.size()) return false;
        const int hi = hex(in[i + 1]), lo = hex(in[i + 2]);
        if (hi < 0 || lo < 0) return false;
        out.push_back(static_cast<char>(hi * 16 + lo));
        i += 2;
    }
    return true;
}

std::string content_type_for(const std::string& path) {
    const std::string ext = lower(fs::path(path).extension().string());
    if (ext == ".html" || ext == ".htm") return "text/html; charset=utf-8";
    if (ext == ".js" || ext == ".mjs") return "text/javascript; charset=utf-8";
    if (ext == ".css") return "text/css; charset=utf-8";
    if (ext == ".json" || ext == ".map") return "application/json";
    if (ext == ".png") return "image/png";
    if (ext == ".svg") return "image/svg+xml";
    if (ext == ".ico") return "image/x-icon";
    if (ext == ".txt" || ext == ".md") return "text/plain; charset=utf-8";
    if (ext == ".csv") return "text/csv; charset=utf-8";
    if (ext == ".wasm") return "application/wasm";
    return "application/octet-stream";
}

// ---- router ---------------------------------------------------------------------------

Router::Router(Options options) : options_(std::move(options)) {
    add("GET", "/api/health", [this](const Request&, const Params&) {
        json j = {{"status", "ok"}, {"version", options_.version}};
        if (health_fields_) j.update(health_fields_());
        return json_response(200, j);
    });
    add("GET", "/api/plants", [](const Request&, const Params&) {
        json list = json::array();
        for (const auto& id : core::plant_ids()) list.push_back(requests::plant_json(*core::make_plant(id)));
        return json_response(200, list);
    });
    add("GET", "/api/plants/{id}", [](const Request&, const Params& p) {
        const std::string& id = p.at("id");
        const auto ids = core::plant_ids();
        if (std::find(ids.begin(), ids.end(), id) == ids.end())
            throw HttpError{404, "unknown plant \"" + id + "\"", "id", "not_found"};
        return json_response(200, requests::plant_detail_json(*core::make_plant(id)));
    });
    // The same model summary for edited parameters: {"params": {...}, "parameter_set": "..."}.
    add(
        "POST", "/api/plants/{id}/model",
        [this](const Request& r, const Params& p) {
            const std::string& id = p.at("id");
            const auto ids = core::plant_ids();
            if (std::find(ids.begin(), ids.end(), id) == ids.end())
                throw HttpError{404, "unknown plant \"" + id + "\"", "id", "not_found"};
            json body = r.body.empty() ? json::object() : parse_json_body(r.body, options_.max_json_depth);
            if (!body.is_object()) throw HttpError{400, "expected a JSON object with params", "body", "value"};
            for (const auto& [key, value] : body.items())
                if (key != "params" && key != "parameter_set")
                    throw HttpError{400, "unknown field \"" + key + "\" (params, parameter_set)", key, "unknown"};
            body["plant"] = id;
            return json_response(200, requests::plant_detail_json(*requests::plant_from_json(body)));
        },
        true);
    add(
        "POST", "/api/design",
        [this](const Request& r, const Params&) {
            requests::Limits limits;
            limits.max_states = options_.max_states;
            return json_response(200, requests::design(parse_json_body(r.body, options_.max_json_depth), limits));
        },
        true);
}

void Router::add(const std::string& method, const std::string& pattern, Handler handler, bool heavy) {
    routes_.push_back({method, split_path(pattern), std::move(handler), heavy});
}

bool Router::is_heavy(const Request& request) const {
    const RequestTarget t = parse_target(request.target);
    if (!t.error.empty()) return false;  // answered 400 at once
    for (const auto& route : routes_) {
        Params params;
        if (route.heavy && route.method == request.method && match(route.pattern, t.segments, params)) return true;
    }
    return false;
}

void Router::set_body_limit(const std::string& method, const std::string& pattern, std::size_t max_body_bytes) {
    const auto segments = split_path(pattern);
    for (auto& route : routes_)
        if (route.method == method && route.pattern == segments) {
            route.body_limit = max_body_bytes;
            return;
        }
    throw std::logic_error("set_body_limit: no route " + method + " " + pattern);
}

std::size_t Router::body_limit(const Request& request, std::size_t fallback) const {
    const RequestTarget t = parse_target(request.target);
    if (!t.error.empty()) return fallback;
    for (const auto& route : routes_) {
        Params params;
        if (route.body_limit && route.method == request.method && match(route.pattern, t.segments, params))
            return route.body_limit;
    }
    return fallback;
}

std::optional<Response> Router::refuse_host(const Request& request) const {
    // With a token the token decides; without one the server answers only to the names it
    // has on loopback: a rebinding page's requests carry its own name as Host.
    if (!options_.token.empty() || options_.allowed_hosts.empty()) return std::nullopt;
    const std::string host = lower(request.header("host"));
    if (std::find(options_.allowed_hosts.begin(), options_.allowed_hosts.end(), host) != options_.allowed_hosts.end())
        return std::nullopt;
    std::string accepted;
    for (const auto& h : options_.allowed_hosts) accepted += (accepted.empty() ? "" : ", ") + h;
    return error_response(403,
                          "Host \"" + host +
                              "\" is not this server; without a token only its loopback names are "
                              "answered (" +
                              accepted + "), so a page that rebinds its name to 127.0.0.1 cannot reach it",
                          "Host", "host");
}

bool Router::origin_allowed(const Request& request, const std::string& origin) const {
    if (std::find(options_.allowed_origins.begin(), options_.allowed_origins.end(), origin) !=
        options_.allowed_origins.end())
        return true;
    // With a token, a page served by this server under a name it does not know (a lab PC's
    // host name) is same-origin with the request: its Origin is the Host it was sent to.
    return !options_.token.empty() && !request.header("host").empty() &&
           lower(origin) == "http://" + lower(request.header("host"));
}

std::optional<Response> Router::refuse_cross_site(const Request& request) const {
    const std::string& m = request.method;
    if (m == "GET" || m == "HEAD" || m == "OPTIONS") return std::nullopt;
    // A browser sends Origin with every POST, PUT, PATCH and DELETE, no-cors ones included;
    // command-line clients send none.
    const std::string origin = request.header("origin");
    if (!origin.empty() && !origin_allowed(request, origin))
        return error_response(403,
                              "cross-site request refused: Origin \"" + origin +
                                  "\" is not this server's; only its own pages may start, stop or delete runs",
                              "Origin", "cross_site");
    if (lower(request.header("sec-fetch-site")) == "cross-site")
        return error_response(403, "cross-site request refused (Sec-Fetch-Site: cross-site)", "Sec-Fetch-Site",
                              "cross_site");
    if (!request.body.empty()) {
        std::string type = lower(request.header("content-type"));
        type = type.substr(0, type.find(';'));
        while (!type.empty() && type.back() == ' ') type.pop_back();
        if (type != "application/json")
            return error_response(415,
                                  "a request body must be sent as Content-Type: application/json" +
                                      (type.empty() ? std::string(" (none given)") : " (got " + type + ")"),
                                  "Content-Type", "content_type");
    }
    return std::nullopt;
}

void Router::add_websocket(const std::string& pattern, WebSocketHandler handler) {
    ws_routes_.push_back({split_path(pattern), std::move(handler)});
}

bool Router::authorized(const Request& request) const {
    if (options_.token.empty()) return true;
    const std::string auth = request.header("authorization");
    if (auth.size() > 7 && lower(auth.substr(0, 7)) == "bearer ") return same_secret(auth.substr(7), options_.token);
    return false;
}

Response Router::handle(const Request& request) const {
    // 4xx answers are the client's business (the access line has the status); a fault of the
    // server's own is logged here, where what() is still known.
    try {
        return dispatch(request);
    } catch (const HttpError& e) {
        if (e.status >= 500) log_http_error(request, e);
        return error_response(e.status, e.message, e.field, e.kind);
    } catch (const requests::RequestError& e) {
        return error_response(400, e.what(), e.field(), e.kind());
    } catch (const core::Error& e) {
        return error_response(400, e.what(), e.field(), requests::error_kind(e));
    } catch (const nlohmann::json::exception& e) {
        // A JSON value of the wrong type that the request layer did not check: still the
        // client's input, so a 400, but a gap in the checks worth a line (the fuzzer hunts them).
        log::warn("router", request.method + " " + request.path() + ": unchecked JSON type, answered 400: " + e.what(),
                  {request.id});
        return error_response(400, std::string("a value in the request has the wrong JSON type: ") + e.what(), "body",
                              "type");
    } catch (const std::exception& e) {
        log::error("router", request.method + " " + request.path() + ": handler failed, answered 500: " + e.what(),
                   {request.id});
        return error_response(500, std::string("internal error: ") + e.what(), "", "internal");
    } catch (...) {
        log::error("router", request.method + " " + request.path() + ": handler threw a non-exception, answered 500",
                   {request.id});
        return error_response(500, "internal error", "", "internal");
    }
}

Response Router::dispatch(const Request& request) const {
    const RequestTarget t = parse_target(request.target);
    if (!t.error.empty()) return bad_target(t);
    if (t.form == RequestTarget::Form::absolute) return dispatch(as_origin_form(request, t), t);
    return dispatch(request, t);
}

Response Router::dispatch(const Request& request, const RequestTarget& t) const {
    if (auto refused = refuse_host(request)) return *refused;
    if (t.form == RequestTarget::Form::asterisk) return server_options(request);
    const std::string& path = t.path;
    const bool api = is_api(t);
    if (api && !authorized(request))
        return error_response(401, "missing or wrong bearer token (Authorization: Bearer ...)", "Authorization",
                              "auth");
    if (api)
        if (auto refused = refuse_cross_site(request)) return *refused;

    const std::string method = request.method == "HEAD" ? "GET" : request.method;
    const auto& segments = t.segments;
    std::vector<std::string> allowed;
    for (const auto& route : routes_) {
        Params params;
        if (!match(route.pattern, segments, params)) continue;
        if (route.method == method) return route.handler(request, params);
        if (std::find(allowed.begin(), allowed.end(), route.method) == allowed.end()) allowed.push_back(route.method);
    }
    if (!allowed.empty()) {
        std::string allow;
        for (const auto& m : allowed) allow += (allow.empty() ? "" : ", ") + m + (m == "GET" ? ", HEAD" : "");
        Response r = error_response(405, "method " + request.method + " not allowed on " + path + "; allowed: " + allow,
                                    "method", "method");
        r.headers.emplace_back("Allow", allow);
        return r;
    }
    if (api) {
        for (const auto& ws : ws_routes_) {
            Params params;
            if (match(ws.pattern, segments, params))
                return error_response(426, path + " is a WebSocket endpoint: upgrade required", "Upgrade", "upgrade");
        }
        return error_response(404, "no route " + path, "target", "not_found");
    }
    if (method != "GET") {
        Response r =
            error_response(405, "method " + request.method + " not allowed on static files", "method", "method");
        r.headers.emplace_back("Allow", "GET, HEAD");
        return r;
    }
    return serve_static(request, path);
}

Response Router::server_options(const Request& request) const {
    if (request.method != "OPTIONS")
        return error_response(400, "'*' is a request-target for OPTIONS only, not " + request.method, "target",
                              "target");
    std::vector<std::string> methods;
    for (const auto& route : routes_)
        if (std::find(methods.begin(), methods.end(), route.method) == methods.end()) methods.push_back(route.method);
    std::string allow;
    for (const auto& m : methods) allow += (allow.empty() ? "" : ", ") + m + (m == "GET" ? ", HEAD" : "");
    Response r;
    r.status = 204;
    r.headers.emplace_back("Allow", allow);
    return r;
}

Response Router::serve_static(const Request&, const std::string& path) const {
    const Response missing = error_response(404, "no file " + path, "target", "not_found");
    if (options_.web_root.empty()) return missing;
    std::error_code ec;
    const fs::path root = fs::canonical(options_.web_root, ec);
    if (ec) return missing;

    std::string decoded;
    if (!percent_decode(path, decoded) || decoded.empty() || decoded[0] != '/' ||
        decoded.find('\0') != std::string::npos)
        return missing;
    fs::path rel;
    for (const auto& seg : split_path(decoded)) {
        if (seg.empty() || seg == ".") continue;
        if (seg == "..") return missing;
        rel /= seg;
    }
    fs::path full = root / rel;
    if (fs::is_directory(full, ec)) full /= "index.html";
    const fs::path real = fs::canonical(full, ec);
    if (ec) return missing;
    // Symlinks pointing out of the root are refused like "..".
    const auto [r_end, p_end] = std::mismatch(root.begin(), root.end(), real.begin(), real.end());
    (void)p_end;
    if (r_end != root.end() || !fs::is_regular_file(real, ec)) return missing;
    const auto size = fs::file_size(real, ec);
    if (ec || size > (64u << 20)) return missing;

    std::ifstream in(real, std::ios::binary);
    if (!in) return missing;
    Response r;
    r.content_type = content_type_for(real.string());
    r.body.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    return r;
}

WebSocketDecision Router::websocket(const Request& request) const {
    const RequestTarget t = parse_target(request.target);
    if (!t.error.empty()) return {bad_target(t), {}};
    if (t.form == RequestTarget::Form::asterisk)
        return {error_response(400, "'*' is a target for OPTIONS only", "target", "target"), {}};
    if (t.form == RequestTarget::Form::absolute) return websocket(as_origin_form(request, t), t);
    return websocket(request, t);
}

WebSocketDecision Router::websocket(const Request& request, const RequestTarget& t) const {
    WebSocketDecision d;
    try {
        const std::string& path = t.path;
        if (auto refused = refuse_host(request)) {
            d.reject = std::move(refused);
            return d;
        }
        // Browsers cannot set Authorization on a WebSocket: ?token= is accepted here too.
        if (!authorized(request) &&
            !(!options_.token.empty() && same_secret(query_param(request.target, "token"), options_.token))) {
            d.reject = error_response(401, "missing or wrong bearer token", "Authorization", "auth");
            return d;
        }
        const std::string origin = request.header("origin");
        if (!origin.empty() && !origin_allowed(request, origin)) {
            d.reject = error_response(403, "WebSocket origin \"" + origin + "\" not allowed", "Origin", "origin");
            return d;
        }
        for (const auto& ws : ws_routes_) {
            Params params;
            if (match(ws.pattern, t.segments, params)) {
                d.route = ws.handler(request, params);
                return d;
            }
        }
        d.reject = error_response(404, "no WebSocket route " + path, "target", "not_found");
    } catch (const HttpError& e) {
        if (e.status >= 500) log_http_error(request, e);
        d.reject = error_response(e.status, e.message, e.field, e.kind);
    } catch (const std::exception& e) {
        log::error("router", "WebSocket " + request.path() + ": handler failed, answered 500: " + e.what(),
                   {request.id});
        d.reject = error_response(500, std::string("internal error: ") + e.what(), "", "internal");
    } catch (...) {
        log::error("router", "WebSocket " + request.path() + ": handler threw a non-exception, answered 500",
                   {request.id});
        d.reject = error_response(500, "internal error", "", "internal");
    }
    return d;
}

}  // namespace fulcrum::server
