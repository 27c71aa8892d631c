#include "core/runtime/clock.hpp"

#include <algorithm>
#include <thread>

namespace fulcrum::core {

double WallClock::wait_until(double t_s) {
    using clock = std::chrono::steady_clock;
    const auto deadline = t0_ + std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(t_s));
    const double period_s = t_s - last_t_s_;
    last_t_s_ = t_s;
    if (clock::now() >= deadline) {
        // Behind: a sleep, however short, lets every other thread of this core run (a
        // sched_yield would not, at SCHED_FIFO); without it a loop that cannot keep up holds
        // its core at 100 %.
        std::this_thread::sleep_for(std::chrono::duration<double>(std::clamp(0.1 * period_s, 1e-6, kBehindYield_s)));
    } else if (spin_.count() > 0) {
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
