#pragma once
// The one owner of a run's time. The loop asks its clock to wait for each sample's deadline
// t_k = k dt (seconds since the run started) and never reads another clock.
//
//   SimulatedClock  fast runs: time is the deadline itself, waiting costs nothing
//   WallClock       real-time runs on a simulator: sleep to the absolute deadline
//                   t0 + t_k on the monotonic clock (never a relative sleep, so lateness does
//                   not accumulate); optionally sleep to spin_s before it and spin the rest
//   RigPacedClock   a rig whose read() blocks until its hardware's next sample: the clock
//                   does not wait, it only measures (the hardware is the time base, each
//                   sample's arrival its t_k)
//
// wait_until returns the lateness [s]: how long after the deadline the wait ended (0 for the
// simulated clock). elapsed() is the time since start() on the clock's own base [s].
#include <chrono>
#include <memory>
#include <string>

namespace fulcrum::core {

class Clock {
public:
    virtual ~Clock() = default;
    virtual void start() = 0;
    virtual double wait_until(double t_s) = 0;
    virtual double elapsed() const = 0;
    // True when elapsed() is wall time, so that overruns mean something.
    virtual bool is_real_time() const = 0;
    virtual std::string name() const = 0;
    // The loop calls it after each read: sample t_s had waited age_s on this machine before
    // the loop took it (Rig::sample_age_s). A clock whose time base is the rig's re-anchors
    // there; the others ignore it.
    virtual void sample_arrived(double /*t_s*/, double /*age_s*/) {}
};

class SimulatedClock : public Clock {
public:
    void start() override { now_ = 0.0; }
    double wait_until(double t_s) override {
        now_ = t_s;
        return 0.0;
    }
    double elapsed() const override { return now_; }
    bool is_real_time() const override { return false; }
    std::string name() const override { return "simulated"; }

private:
    double now_ = 0.0;
};

class WallClock : public Clock {
public:
    // spin_s: the last part of each wait spent spinning instead of sleeping (0: sleep only).
    // Spinning trades a core for less wake-up jitter; bench/runtime_bench measures both.
    // A deadline already past is not a free pass: the loop still gives the CPU away for a
    // tenth of its period (at most kBehindYield_s), so a loop that cannot keep up (at
    // SCHED_FIFO, too) never starves the server or the other runs; it reports the lateness.
    static constexpr double kBehindYield_s = 100e-6;
    explicit WallClock(double spin_s = 0.0) : spin_(std::chrono::duration<double>(spin_s)) {}
    void start() override { t0_ = std::chrono::steady_clock::now(); }
    double wait_until(double t_s) override;
    double elapsed() const override {
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
    }
    bool is_real_time() const override { return true; }
    std::string name() const override { return spin_.count() > 0 ? "wall+spin" : "wall"; }

private:
    std::chrono::duration<double> spin_;
    std::chrono::steady_clock::time_point t0_{};
    double last_t_s_ = 0.0;  // the previous deadline, for the period
};

class RigPacedClock : public Clock {
public:
    void start() override { t0_ = std::chrono::steady_clock::now(); }
    // The rig's read() does the waiting; lateness is how far wall time is past the deadline.
    double wait_until(double t_s) override {
        const double late = elapsed() - t_s;
        return late > 0 ? late : 0.0;
    }
    double elapsed() const override {
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
    }
    bool is_real_time() const override { return true; }
    std::string name() const override { return "rig"; }
    // Sample k arrived at now - age_s: on the rig's time base that is t_k, so the schedule is
    // re-anchored there at every sample. The rig's clock (a microcontroller's crystal, an
    // emulator that pauses when this machine is late) drifts from this one, 100 ppm is 0.36 s
    // an hour, and drift is not lateness: the deadline of sample k + 1 is one period after
    // sample k arrived, and an overrun is a sample whose processing ended after the next one
    // was due (this machine fell behind the rig). A rig that stops ticking is the driver's to
    // see (the serial rig checks the device's own clock between two samples).
    void sample_arrived(double t_s, double age_s) override {
        t0_ = std::chrono::steady_clock::now() -
              std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(t_s + age_s));
    }

private:
    std::chrono::steady_clock::time_point t0_{};
};

}  // namespace fulcrum::core
