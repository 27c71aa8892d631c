// The serial round trip at 1 kHz over a pseudo-terminal with the virtual device
// (drivers/virtual): a host-mode host on a SerialPort at 1,000,000 baud answers each SAMPLE with
// a COMMAND, as the serial rig driver will.
//   latency   = host clock at "command written" - host clock when the read holding the SAMPLE
//               returned   (the host's own share: decode, compute, encode, write) [us]
//   in time   = the share of samples without FS_FLAG_LATE_CMD, i.e. whose tick found the
//               command for the sample before it (the firmware's own count; the pty's transit
//               both ways and the device's wake-up are in it)
// When a read returns several samples (the host fell behind), only the newest is answered
// (`skipped` counts the others): answering a stale one cannot be on time. A watchdog trip is
// re-armed by a CONFIGURE and counted. The device thread asks for SCHED_FIFO itself
// (dev_sched_fifo); arg fifo=0 leaves the host at normal priority, fifo=1 puts it at SCHED_FIFO
// 20 when allowed (sched_fifo = 1), as the rig driver's loop would run.
// Run: build-*/bench/serial_bench (about 25 s: 10,000 samples per case).
#include <benchmark/benchmark.h>
#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <vector>

#include "drivers/protocol/fulcrum_serial.h"
#include "drivers/serial/serial_port.hpp"
#include "drivers/virtual/virtual_device.hpp"

namespace {

using fulcrum::drivers::SerialPort;
using fulcrum::drivers::SerialStatus;
using steady = std::chrono::steady_clock;

constexpr double kPi = 3.14159265358979323846;

struct Host {
    SerialPort port;
    fs_decoder rx{};
    std::uint16_t seq = 0;

    Host() { fs_decoder_init(&rx); }
    bool send(std::uint8_t type, const std::uint8_t* payload, std::size_t n) {
        std::uint8_t wire[FS_MAX_ENCODED];
        const std::size_t len = fs_frame_encode(type, ++seq, payload, n, wire);
        return port.write_all(wire, len, 100000) == SerialStatus::ok;
    }
    // CONFIGURE in host mode until its ACK.
    bool configure() {
        fs_configure c{};
        c.period_us = 1000;
        c.mode = FS_MODE_HOST;
        c.pwm_limit = 255;
        std::uint8_t p[FS_CONFIGURE_SIZE], buf[256];
        fs_configure_write(&c, p);
        for (int attempt = 0; attempt < 10; ++attempt) {
            if (!send(FS_CONFIGURE, p, sizeof p)) return false;
            const std::uint16_t sent = seq;
            const auto until = steady::now() + std::chrono::milliseconds(200);
            while (steady::now() < until) {
                std::size_t got = 0;
                if (port.read_some(buf, sizeof buf, 20000, got) != SerialStatus::ok) continue;
                fs_frame f{};
                fs_ack a{};
                for (std::size_t i = 0; i < got; ++i)
                    if (fs_decoder_push(&rx, buf[i], &f) == FS_FRAME && fs_ack_read(&f, &a) && a.type == FS_CONFIGURE &&
                        a.seq == sent)
                        return true;
            }
        }
        return false;
    }
};

double percentile(std::vector<double>& v, double q) {
    if (v.empty()) return 0.0;
    const std::size_t k = std::min(v.size() - 1, static_cast<std::size_t>(std::floor(q * static_cast<double>(v.size() - 1))));
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
    return v[k];
}

void BM_serial_round_trip_1khz(benchmark::State& state) {
    const bool want_fifo = state.range(0) != 0;
    bool fifo = false;
    int old_policy = SCHED_OTHER;
    sched_param old_param{};
    pthread_getschedparam(pthread_self(), &old_policy, &old_param);
    if (want_fifo) {
        sched_param sp{};
        sp.sched_priority = 20;
        fifo = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
    }
    {
        fulcrum::drivers::VirtualDeviceConfig cfg;
        cfg.x0 << 0, kPi, 0, 0;  // hanging at rest: the small commands below barely move it
        fulcrum::drivers::VirtualDevice device(cfg);
        Host host;
        if (!device.start() || host.port.open(device.path(), 1000000) != SerialStatus::ok || !host.configure()) {
            state.SkipWithError("cannot start the virtual device, open its pty or configure it");
            pthread_setschedparam(pthread_self(), old_policy, &old_param);
            return;
        }
        std::vector<double> latency_us;
        latency_us.reserve(static_cast<std::size_t>(state.max_iterations));
        std::uint64_t samples = 0, on_time = 0, judged = 0, skipped = 0, rearmed = 0;
        bool answered_last = false;
        std::uint8_t buf[512];
        for (auto _ : state) {
            // The next read that brings at least one sample; its newest is answered.
            fs_sample newest{};
            std::uint16_t newest_seq = 0;
            int in_read = 0;
            steady::time_point arrived{};
            while (in_read == 0) {
                std::size_t got = 0;
                const SerialStatus st = host.port.read_some(buf, sizeof buf, 100000, got);
                if (st == SerialStatus::timeout) continue;
                if (st != SerialStatus::ok) {
                    state.SkipWithError("the line went away");
                    break;
                }
                arrived = steady::now();
                fs_frame f{};
                for (std::size_t i = 0; i < got; ++i) {
                    fs_sample s{};
                    if (fs_decoder_push(&host.rx, buf[i], &f) != FS_FRAME || !fs_sample_read(&f, &s)) continue;
                    ++samples;
                    ++in_read;
                    // Judged once a command went out for the sample before it.
                    if (answered_last) {
                        ++judged;
                        if (!(s.flags & FS_FLAG_LATE_CMD)) ++on_time;
                    }
                    answered_last = false;
                    newest = s;
                    newest_seq = f.seq;
                }
            }
            if (in_read == 0) break;
            skipped += static_cast<std::uint64_t>(in_read - 1);
            if (newest.flags & FS_FLAG_WATCHDOG) {
                ++rearmed;
                if (!host.configure()) {
                    state.SkipWithError("re-arming the watchdog failed");
                    break;
                }
                continue;
            }
            std::uint8_t p[FS_COMMAND_SIZE];
            const fs_command c{static_cast<std::int16_t>(newest_seq % 2 ? 10 : -10), newest_seq};
            fs_command_write(&c, p);
            if (!host.send(FS_COMMAND, p, sizeof p)) {
                state.SkipWithError("writing a command failed");
                break;
            }
            latency_us.push_back(std::chrono::duration<double, std::micro>(steady::now() - arrived).count());
            answered_last = true;
        }
        const auto st = device.stats();
        state.counters["sched_fifo"] = fifo ? 1 : 0;
        state.counters["samples"] = static_cast<double>(samples);
        state.counters["lat_p50_us"] = percentile(latency_us, 0.50);
        state.counters["lat_p99_us"] = percentile(latency_us, 0.99);
        state.counters["lat_max_us"] = latency_us.empty() ? 0.0 : *std::max_element(latency_us.begin(), latency_us.end());
        state.counters["in_time_share"] = judged ? static_cast<double>(on_time) / static_cast<double>(judged) : 0.0;
        state.counters["skipped"] = static_cast<double>(skipped);
        state.counters["rearmed"] = static_cast<double>(rearmed);
        state.counters["dev_late_cmds"] = st.late_commands;
        state.counters["dev_missed"] = static_cast<double>(st.missed_commands);
        state.counters["dev_late_ticks"] = static_cast<double>(st.late_ticks);
        state.counters["dev_sched_fifo"] = st.sched_fifo ? 1 : 0;
    }
    pthread_setschedparam(pthread_self(), old_policy, &old_param);
}
BENCHMARK(BM_serial_round_trip_1khz)
    ->ArgName("fifo")
    ->Arg(0)
    ->Arg(1)
    ->Iterations(10000)
    ->Unit(benchmark::kMicrosecond)
    ->UseRealTime();

}  // namespace
