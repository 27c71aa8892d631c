#include "core/runtime/clock.hpp"

#include <thread>

namespace fulcrum::core {

double WallClock::wait_until(double t_s) {
    using clock = std::chrono::steady_clock;
    const auto deadline = t0_ + std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(t_s));
    if (spin_.count() > 0) {
        // Sleep to just before the deadline, then spin: the kernel's wake-up latency lands in
        // the spin instead of after the deadline.
        const auto wake = deadline - std::chrono::duration_cast<clock::duration>(spin_);
        if (clock::now() < wake) std::this_thread::sleep_until(wake);
        while (clock::now() < deadline) {
        }
    } else {
        std::this_thread::sleep_until(deadline);
    }
    return std::chrono::duration<double>(clock::now() - deadline).count();
}

}  // namespace fulcrum::core
