// libFuzzer target for the serial frame decoder (drivers/protocol/fulcrum_serial.h): any byte
// stream must decode to frames or counted errors, never a read or write out of bounds (ASan)
// or undefined behaviour (UBSan); every frame it accepts must re-encode to the same bytes.
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "drivers/protocol/fulcrum_serial.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    fs_decoder d;
    fs_decoder_init(&d);
    fs_frame f{};
    std::uint32_t frames = 0, bad = 0;
    for (std::size_t i = 0; i < size; ++i) {
        const int r = fs_decoder_push(&d, data[i], &f);
        if (r == FS_BAD) ++bad;
        if (r != FS_FRAME) continue;
        ++frames;
        if (f.length > FS_MAX_PAYLOAD) __builtin_trap();
        // What was accepted is exactly what an encoder makes of it.
        std::uint8_t wire[FS_MAX_ENCODED];
        const std::size_t n = fs_frame_encode(f.type, f.seq, f.payload, f.length, wire);
        fs_decoder again;
        fs_decoder_init(&again);
        fs_frame g{};
        int last = FS_MORE;
        for (std::size_t k = 0; k < n; ++k) last = fs_decoder_push(&again, wire[k], &g);
        if (last != FS_FRAME || g.type != f.type || g.seq != f.seq || g.length != f.length ||
            std::memcmp(g.payload, f.payload, f.length) != 0)
            __builtin_trap();
        fs_sample s;
        fs_configure c;
        (void)fs_sample_read(&f, &s);
        (void)fs_configure_read(&f, &c);
    }
    if (d.frames_ok != frames) __builtin_trap();
    if (d.crc_errors + d.cobs_errors + d.version_errors + d.overflows != bad) __builtin_trap();
    return 0;
}
