// libFuzzer target for the request parsers: any bytes as a design, c2d or simulate spec must
// give a result or a RequestError, never a crash, a hang, a sanitizer report or any other
// exception. Built by CMake with -DFULCRUM_FUZZ=ON and clang (see scripts/fuzz.sh).
//
// Findings (the fuzzer stops on a trap): an exception that is not a core::Error (a
// nlohmann::json exception, a std::exception: a field read without a type check), a
// core::Error that is not a RequestError (an error the request layer forgot to name), and a
// RequestError of kind "internal" (the request layer's own safety net caught one of those).
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string_view>

#include "core/control/errors.hpp"
#include "requests/design.hpp"
#include "requests/json_parse.hpp"
#include "requests/plant_request.hpp"
#include "requests/run_request.hpp"

namespace {

[[noreturn]] void finding(const char* what, const char* message) {
    std::fprintf(stderr, "requests_fuzz: %s: %s\n", what, message);
    __builtin_trap();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    if (size == 0) return 0;
    // The first byte picks the parser; the rest is the request text.
    const int which = data[0] % 4;
    const std::string_view text(reinterpret_cast<const char*>(data + 1), size - 1);
    try {
        const nlohmann::json spec = fulcrum::requests::parse_request_json(text);
        if (which == 0) {
            (void)fulcrum::requests::design(spec);
        } else if (which == 1) {
            (void)fulcrum::requests::c2d(spec);
        } else if (which == 2) {
            // prepare_run validates the whole spec and builds rig and controller without
            // running: the fuzzer would otherwise spend its time simulating.
            (void)fulcrum::requests::prepare_run(spec);
        } else {
            (void)fulcrum::requests::plant_detail_json(*fulcrum::requests::plant_from_json(spec));
        }
    } catch (const fulcrum::requests::RequestError& e) {
        // A clear, typed error naming the field is the expected answer to bad input.
        if (e.kind() == "internal") finding("internal error", e.what());
    } catch (const fulcrum::core::Error& e) {
        finding("a core::Error that is not a RequestError", e.what());
    } catch (const std::exception& e) {
        finding("an exception that is not a core::Error", e.what());
    } catch (...) {
        finding("an exception that is not a std::exception", "?");
    }
    return 0;
}
