#pragma once
// Real clients for the server tests: Beast's synchronous HTTP client (one connection per
// call) and WebSocket client, against a server on 127.0.0.1.
#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <catch2/catch.hpp>
#include <chrono>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

namespace fulcrum::test {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace net = boost::asio;
namespace fs = std::filesystem;
using nlohmann::json;

struct Reply {
    int status = 0;
    std::string body;
    std::map<std::string, std::string> headers;
    json json_body() const { return json::parse(body); }
    std::string header(const std::string& name) const {
        const auto it = headers.find(name);
        return it == headers.end() ? std::string() : it->second;
    }
};

// One request from the client address `source` ("127.0.0.2": a second client on Linux
// loopback; "" for any), the target sent as given ("api/runs", "*", "http://h:p/api/runs").
inline Reply call_from(const std::string& source, unsigned short port, http::verb method, const std::string& target,
                       const std::string& body = "", const std::map<std::string, std::string>& headers = {}) {
    net::io_context ioc;
    beast::tcp_stream stream(ioc);
    if (!source.empty()) {
        stream.socket().open(net::ip::tcp::v4());
        stream.socket().bind(net::ip::tcp::endpoint(net::ip::make_address(source), 0));
    }
    stream.connect(net::ip::tcp::endpoint(net::ip::make_address("127.0.0.1"), port));
    stream.expires_after(std::chrono::seconds(20));
    http::request<http::string_body> req{method, target, 11};
    // The Host a browser sends to this server; `headers` may replace it (DNS rebinding tests)
    // and the Content-Type (cross-site tests).
    req.set(http::field::host, "127.0.0.1:" + std::to_string(port));
    if (!body.empty() || method == http::verb::post) {
        req.set(http::field::content_type, "application/json");
        req.body() = body;
        req.prepare_payload();
    }
    for (const auto& [k, v] : headers) req.set(k, v);
    http::write(stream, req);
    beast::flat_buffer buffer;
    http::response_parser<http::string_body> parser;
    parser.body_limit(64u << 20);
    http::read(stream, buffer, parser);
    const auto& res = parser.get();
    Reply r;
    r.status = static_cast<int>(res.result_int());
    r.body = res.body();
    for (const auto& f : res) r.headers[std::string(f.name_string())] = std::string(f.value());
    beast::error_code ignored;
    stream.socket().shutdown(net::ip::tcp::socket::shutdown_both, ignored);
    return r;
}

inline Reply call(unsigned short port, http::verb method, const std::string& target, const std::string& body = "",
                  const std::map<std::string, std::string>& headers = {}) {
    return call_from("", port, method, target, body, headers);
}

inline Reply get(unsigned short port, const std::string& target,
                 const std::map<std::string, std::string>& headers = {}) {
    return call(port, http::verb::get, target, "", headers);
}

// An upgrade request by hand, to see the refusal's status and JSON body.
inline Reply upgrade(unsigned short port, const std::string& target, std::map<std::string, std::string> headers = {}) {
    headers["Connection"] = "Upgrade";
    headers["Upgrade"] = "websocket";
    headers["Sec-WebSocket-Version"] = "13";
    headers["Sec-WebSocket-Key"] = "dGhlIHNhbXBsZSBub25jZQ==";
    return call(port, http::verb::get, target, "", headers);
}

struct WsClient {
    net::io_context ioc;
    websocket::stream<beast::tcp_stream> ws{ioc};
    beast::flat_buffer buffer;

    // Throws beast::system_error when the handshake is refused.
    void connect(unsigned short port, const std::string& target, const std::string& origin = "") {
        beast::get_lowest_layer(ws).connect(net::ip::tcp::endpoint(net::ip::make_address("127.0.0.1"), port));
        beast::get_lowest_layer(ws).expires_after(std::chrono::seconds(20));
        ws.set_option(websocket::stream_base::decorator([origin](websocket::request_type& req) {
            if (!origin.empty()) req.set(http::field::origin, origin);
        }));
        ws.handshake("127.0.0.1:" + std::to_string(port), target);
    }
    std::string read() {
        buffer.consume(buffer.size());
        ws.read(buffer);
        return beast::buffers_to_string(buffer.data());
    }
    void write(const std::string& text) {
        ws.text(true);
        ws.write(net::buffer(text));
    }
};

}  // namespace fulcrum::test
