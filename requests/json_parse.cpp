#include "requests/json_parse.hpp"

#include <string>

#include "requests/design.hpp"

namespace fulcrum::requests {

namespace {
// Thrown from the parser's callback to stop it at the first bracket past the limit.
struct TooDeep {};
}  // namespace

nlohmann::json parse_request_json(std::string_view text, std::size_t max_depth) {
    using json = nlohmann::json;
    // The callback sees every value as it is parsed, with the number of containers open
    // around it: a container starting at depth d is at level d + 1. nlohmann's parser is
    // iterative, so refusing here bounds every later walk of the document.
    const json::parser_callback_t refuse_deep = [max_depth](int depth, json::parse_event_t event, json&) {
        if ((event == json::parse_event_t::object_start || event == json::parse_event_t::array_start) &&
            static_cast<std::size_t>(depth) >= max_depth)
            throw TooDeep{};
        return true;
    };
    const std::string limit = std::to_string(max_depth);
    try {
        return json::parse(text.begin(), text.end(), refuse_deep);
    } catch (const TooDeep&) {
        throw RequestError("body",
                           "request body is nested deeper than " + limit +
                               " levels (arrays and objects inside each other); at most " + limit +
                               " are accepted",
                           "too_deep");
    } catch (const json::out_of_range& e) {
        // 1e999 and the like: the parser refuses a number that overflows a double.
        throw RequestError("body",
                           std::string("request body is not valid JSON: it has a number that is not finite (too "
                                       "large for a double; every number must be finite): ") +
                               e.what(),
                           "json");
    } catch (const json::exception& e) {
        throw RequestError("body",
                           std::string("request body is not valid JSON: ") + e.what() +
                               " (JSON has no NaN or Infinity: every number must be finite)",
                           "json");
    }
}

}  // namespace fulcrum::requests
