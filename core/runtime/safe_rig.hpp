#pragma once
// The safety layer around every hardware rig (the serial Arduino rig now, the DAQ rigs
// later): a Rig that owns the hardware rig and stands between it and the loop.
//
//   write:  u_cmd -> clamp to [-saturation_v, +saturation_v] -> slew limit
//           |u_k - u_{k-1}| <= slew_v_per_s * period -> the hardware
//   read:   the hardware's measurement, then the envelope: a measured channel outside
//           [min, max] of its limit (in the channel's unit: rad) is a trip
// A trip is a RigStatus::error with last_error() naming the channel, its value and the limit
// in degrees; the loop then stops the run, and its RigSession sends the zero command and
// deactivates (the hardware rig confirms the stop). The other stops the issue lists belong
// where the fact is known: consecutive overruns (the loop's overrun_stop, which a request on a
// hardware rig always sets), a lost link and a CRC-error burst (the driver's read).
//
// It never re-arms anything: whether a tripped rig may run again is the server's latch
// (server/rig_registry.hpp), not this object's, which lives for one run.
#include <Eigen/Dense>
#include <atomic>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/runtime/rig.hpp"

namespace fulcrum::core {

struct EnvelopeLimit {
    std::string channel;          // a measured channel's name ("arm", "pendulum")
    double min = 0.0, max = 0.0;  // in the channel's unit [rad]
};

struct SafetyLimits {
    double saturation_v = 12.0;           // |u| <= this [V]
    std::optional<double> slew_v_per_s;   // |du/dt| <= this [V/s]; nullopt: no slew limit
    std::vector<EnvelopeLimit> envelope;  // the run stops when a channel leaves its range
};

// What stopped the run: this layer's envelope; the device's own latch (its watchdog, its
// limit: the device reported it); the link as the host's driver saw it (lost, stalled,
// sequence fault, CRC burst, malformed frames).
enum class SafetyTrip { none, envelope, device, link };
const char* to_string(SafetyTrip trip);

class SafeRig final : public Rig {
public:
    // Throws std::invalid_argument for a limit naming no measured channel of `hardware`, a
    // saturation <= 0, an empty range or a slew <= 0.
    SafeRig(std::unique_ptr<Rig> hardware, SafetyLimits limits);

    const std::vector<Channel>& measured_channels() const override { return hw_->measured_channels(); }
    const std::vector<Channel>& command_channels() const override { return hw_->command_channels(); }
    RigStatus configure() override;
    RigStatus activate() override;
    RigStatus read(double t, double period) override;
    RigStatus write(double t, double period, const Eigen::VectorXd& u) override;
    RigStatus deactivate() override;
    const Eigen::VectorXd& measurements() const override { return hw_->measurements(); }
    const Eigen::VectorXd& applied() const override { return hw_->applied(); }
    bool paces_itself() const override { return hw_->paces_itself(); }
    double sample_age_s() const override { return hw_->sample_age_s(); }
    const std::string& last_error() const override { return error_; }
    FaultOrigin fault_origin() const override {
        return trip() == SafetyTrip::envelope ? FaultOrigin::host : hw_->fault_origin();
    }
    bool held() const override { return hw_->held(); }

    // What stopped the run, if this layer or the hardware did. The shared one may be read
    // from any thread and outlive this rig (the run's live link statistics carry it).
    SafetyTrip trip() const { return trip_->load(std::memory_order_relaxed); }
    std::shared_ptr<const std::atomic<SafetyTrip>> shared_trip() const { return trip_; }
    Rig& hardware() { return *hw_; }
    const SafetyLimits& limits() const { return limits_; }

private:
    RigStatus from_hardware(RigStatus s);
    std::unique_ptr<Rig> hw_;
    SafetyLimits limits_;
    std::vector<Eigen::Index> envelope_index_;
    Eigen::VectorXd u_, u_last_;
    bool have_last_ = false;
    std::shared_ptr<std::atomic<SafetyTrip>> trip_ = std::make_shared<std::atomic<SafetyTrip>>(SafetyTrip::none);
    std::string error_;
};

}  // namespace fulcrum::core
