// libFuzzer target for the request parsers: any bytes as a design, c2d or simulate spec must
// give a result or a typed error, never a crash, a hang or a sanitizer report.
// Built by CMake with -DFULCRUM_FUZZ=ON and clang (see scripts/fuzz.sh).
#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>

#include "core/control/errors.hpp"
#include "requests/design.hpp"
#include "requests/run_request.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    if (size == 0) return 0;
    // The first byte picks the parser; the rest is the request text.
    const int which = data[0] % 3;
    const std::string text(reinterpret_cast<const char*>(data + 1), size - 1);
    const nlohmann::json spec = nlohmann::json::parse(text, nullptr, false);
    if (spec.is_discarded()) return 0;
    try {
        if (which == 0) {
            (void)fulcrum::requests::design(spec);
        } else if (which == 1) {
            (void)fulcrum::requests::c2d(spec);
        } else {
            // prepare_run validates the whole spec and builds rig and controller without
            // running: the fuzzer would otherwise spend its time simulating.
            (void)fulcrum::requests::prepare_run(spec);
        }
    } catch (const fulcrum::core::Error&) {
        // A clear, typed error is the expected answer to bad input.
    } catch (const nlohmann::json::exception&) {
        // A value of the wrong JSON type deep in a field: also an answer, though it should
        // become a core::Error; the fuzzer reports it as a finding when run with -DSTRICT.
#ifdef FULCRUM_FUZZ_STRICT
        __builtin_trap();
#endif
    }
    return 0;
}
