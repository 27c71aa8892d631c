#include <catch2/catch.hpp>

#include <chrono>
#include <string>

#include "requests/design.hpp"
#include "requests/json_parse.hpp"

using fulcrum::requests::parse_request_json;
using fulcrum::requests::RequestError;
using nlohmann::json;
using Catch::Matchers::Contains;

namespace {

std::string nested_arrays(std::size_t depth, const std::string& inner = "1") {
    return std::string(depth, '[') + inner + std::string(depth, ']');
}

std::string nested_objects(std::size_t depth) {
    std::string s;
    for (std::size_t i = 0; i < depth; ++i) s += "{\"a\":";
    s += "1";
    s += std::string(depth, '}');
    return s;
}

// The RequestError parse_request_json throws for text (FAIL when it throws none).
RequestError refusal(const std::string& text, std::size_t max_depth = 64) {
    try {
        (void)parse_request_json(text, max_depth);
    } catch (const RequestError& e) {
        return e;
    }
    FAIL("no error for " << text.substr(0, 80));
    return RequestError("", "", "");
}

}  // namespace

TEST_CASE("parse_request_json reads a request like nlohmann's parser", "[json_parse]") {
    const std::string text = R"({"plant": "seesaw", "x0": [-0.374, 0.2, 0, 0], "controller": {"K": [[1, 2, 3, 4]]},
                                 "name": "a \"quoted\" [name]", "n": 12345678901234, "f": 1.5e-300})";
    CHECK(parse_request_json(text) == json::parse(text));
    CHECK(parse_request_json("[]") == json::array());
    CHECK(parse_request_json("  3 ") == json(3));
}

TEST_CASE("nesting: exactly 64 levels pass, 65 are refused naming the body", "[json_parse]") {
    const json deep64 = parse_request_json(nested_arrays(64));
    const json* j = &deep64;
    int levels = 0;
    while (j->is_array()) {
        ++levels;
        j = &(*j)[0];
    }
    CHECK(levels == 64);
    CHECK(*j == 1);
    CHECK(parse_request_json(nested_objects(64)).is_object());

    for (const std::string& text : {nested_arrays(65), nested_objects(65)}) {
        const RequestError e = refusal(text);
        CHECK(e.field() == "body");
        CHECK(e.kind() == "too_deep");
        CHECK_THAT(e.what(), Contains("nested deeper than 64 levels"));
    }
    // Objects and arrays count alike: 32 of each, alternating, is 64.
    std::string mixed;
    for (int i = 0; i < 32; ++i) mixed += "{\"k\":[";
    mixed += "0";
    for (int i = 0; i < 32; ++i) mixed += "]}";
    CHECK_NOTHROW(parse_request_json(mixed));
    CHECK(refusal("[" + mixed + "]").kind() == "too_deep");
}

TEST_CASE("nesting: the limit is the caller's", "[json_parse]") {
    CHECK_NOTHROW(parse_request_json("[[1]]", 2));
    CHECK(refusal("[[[1]]]", 2).kind() == "too_deep");
    CHECK_THAT(refusal("[[[1]]]", 2).what(), Contains("nested deeper than 2 levels"));
    CHECK_NOTHROW(parse_request_json("5", 0));
    CHECK(refusal("[]", 0).kind() == "too_deep");
}

TEST_CASE("nesting: 100,000 levels are refused at once, without a stack overflow", "[json_parse]") {
    // nlohmann's parser itself is iterative, but everything after it (dump, copy, compare,
    // our own walks) recurses; refused during the parse, none of that ever runs.
    for (const std::string& text : {nested_arrays(100000), std::string(100000, '['), nested_objects(100000)}) {
        const auto t0 = std::chrono::steady_clock::now();
        const RequestError e = refusal(text);
        const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
        CHECK(e.kind() == "too_deep");
        CHECK(ms < 50.0);
    }
}

TEST_CASE("nesting: brackets inside strings do not count, escapes included", "[json_parse]") {
    const std::string brackets(1000, '[');
    const json j = parse_request_json("{\"name\": \"" + brackets + "\", \"d\": \"]]]{{{\\\"[[[\\\\\"}");
    CHECK(j["name"] == brackets);
    CHECK(j["d"] == "]]]{{{\"[[[\\");
    // An escaped quote does not end the string: the brackets after it are still inside it.
    CHECK_NOTHROW(parse_request_json("[\"\\\"" + brackets + "\"]", 2));
    // Keys are strings too.
    CHECK_NOTHROW(parse_request_json("{\"" + brackets + "\": 1}", 1));
    // And the brackets after a string still count.
    CHECK(refusal("[\"[\", [[1]]]", 2).kind() == "too_deep");
}

TEST_CASE("invalid JSON and numbers beyond a double are refused naming the body", "[json_parse]") {
    for (const std::string& text : {std::string("{\"model\": "), std::string("[1, 2,"), std::string("{\"a\": NaN}"),
                                    std::string("[Infinity]"), std::string(""), std::string("{\"\xff\": 1}"),
                                    std::string("[1] x")}) {
        const RequestError e = refusal(text);
        CHECK(e.field() == "body");
        CHECK(e.kind() == "json");
        CHECK_THAT(e.what(), Contains("request body is not valid JSON"));
    }
    const RequestError big = refusal("{\"R\": 1e999}");
    CHECK(big.field() == "body");
    CHECK(big.kind() == "json");
    CHECK_THAT(big.what(), Contains("not finite"));
    CHECK(refusal("[-1e400]").kind() == "json");
}
