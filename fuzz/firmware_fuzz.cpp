// libFuzzer target for the firmware's receive path (drivers/arduino/firmware_core.h): any
// bytes from the host, interleaved with ticks, must never crash it (ASan, UBSan), and the PWM
// it applies must always be 0 when it is not running or has latched a fault, and within the
// configured limit otherwise.
#include <cstddef>
#include <cstdint>

#include "drivers/arduino/firmware_core.h"

namespace {
struct Board {
    std::uint32_t t = 0;
    std::uint16_t arm = 0, pendulum = 0;
    std::int16_t pwm = 0;
};
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    Board b;
    const fw_hooks hooks = {
        [](void* c) { return static_cast<Board*>(c)->t; },
        [](void* c, std::uint16_t* a, std::uint16_t* p) {
            *a = static_cast<Board*>(c)->arm;
            *p = static_cast<Board*>(c)->pendulum;
        },
        [](void* c, std::int16_t pwm) { static_cast<Board*>(c)->pwm = pwm; },
        [](void*, const std::uint8_t*, std::size_t) {},
        &b};
    fw_state fw;
    fw_init(&fw, &hooks);
    for (std::size_t i = 0; i < size; ++i) {
        // A byte with the top bits 0xE0 is a tick; its low bits move the encoders.
        if ((data[i] & 0xE0u) == 0xE0u) {
            b.t += 1000;
            b.arm = static_cast<std::uint16_t>(b.arm * 31u + data[i]);
            b.pendulum = static_cast<std::uint16_t>(b.pendulum * 17u + data[i]);
            fw_tick(&fw);
            const bool zero = !fw.running || fw.latched;
            if (zero && b.pwm != 0) __builtin_trap();
            if (!zero && (b.pwm > static_cast<int>(fw.cfg.pwm_limit) || b.pwm < -static_cast<int>(fw.cfg.pwm_limit)))
                __builtin_trap();
        } else {
            fw_receive(&fw, data[i]);
        }
    }
    return 0;
}
