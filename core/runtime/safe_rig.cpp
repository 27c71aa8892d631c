#include "core/runtime/safe_rig.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace fulcrum::core {

const char* to_string(SafetyTrip trip) {
    switch (trip) {
        case SafetyTrip::none: return "none";
        case SafetyTrip::envelope: return "envelope";
        case SafetyTrip::device: return "device";
        case SafetyTrip::link: return "link";
    }
    return "unknown";
}

namespace {
constexpr double kDegPerRad = 57.29577951308232;

std::string deg(double rad) {
    char b[32];
    std::snprintf(b, sizeof b, "%.1f", rad * kDegPerRad);
    return b;
}
}  // namespace

SafeRig::SafeRig(std::unique_ptr<Rig> hardware, SafetyLimits limits)
    : hw_(std::move(hardware)), limits_(std::move(limits)) {
    if (!hw_) throw std::invalid_argument("SafeRig needs a rig");
    if (!(limits_.saturation_v > 0) || !std::isfinite(limits_.saturation_v))
        throw std::invalid_argument("saturation_v must be a finite number > 0");
    if (limits_.slew_v_per_s && !(*limits_.slew_v_per_s > 0)) throw std::invalid_argument("slew_v_per_s must be > 0");
    const auto& channels = hw_->measured_channels();
    for (const auto& e : limits_.envelope) {
        const auto it =
            std::find_if(channels.begin(), channels.end(), [&](const Channel& c) { return c.name == e.channel; });
        if (it == channels.end())
            throw std::invalid_argument("envelope limit on \"" + e.channel + "\", which the rig does not measure");
        if (!(e.min < e.max)) throw std::invalid_argument("envelope of \"" + e.channel + "\" is empty");
        envelope_index_.push_back(static_cast<Eigen::Index>(it - channels.begin()));
    }
    u_ = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(hw_->command_channels().size()));
    u_last_ = u_;
}

RigStatus SafeRig::from_hardware(RigStatus s) {
    if (s != RigStatus::ok) {
        // Who found it: the device latched it itself, or the driver saw it on the line.
        if (trip() == SafetyTrip::none)
            trip_->store(hw_->fault_origin() == FaultOrigin::device ? SafetyTrip::device : SafetyTrip::link,
                         std::memory_order_relaxed);
        error_ = hw_->last_error();
    }
    return s;
}

RigStatus SafeRig::configure() {
    error_.clear();
    trip_->store(SafetyTrip::none, std::memory_order_relaxed);
    return from_hardware(hw_->configure());
}

RigStatus SafeRig::activate() {
    have_last_ = false;
    u_last_.setZero();
    return from_hardware(hw_->activate());
}

RigStatus SafeRig::read(double t, double period) {
    const RigStatus s = hw_->read(t, period);
    if (s != RigStatus::ok) return from_hardware(s);
    const Eigen::VectorXd& y = hw_->measurements();
    for (std::size_t i = 0; i < envelope_index_.size(); ++i) {
        const EnvelopeLimit& e = limits_.envelope[i];
        const double v = y(envelope_index_[i]);
        if (!(v >= e.min && v <= e.max)) {
            trip_->store(SafetyTrip::envelope, std::memory_order_relaxed);
            error_ = "safety envelope: " + e.channel + " = " + deg(v) + " deg is outside [" + deg(e.min) + ", " +
                     deg(e.max) + "] deg";
            return RigStatus::error;
        }
    }
    return RigStatus::ok;
}

RigStatus SafeRig::write(double t, double period, const Eigen::VectorXd& u) {
    if (u.size() != u_.size()) {
        error_ = "write got " + std::to_string(u.size()) + " commands for " + std::to_string(u_.size()) + " inputs";
        return RigStatus::error;
    }
    const double sat = limits_.saturation_v;
    for (Eigen::Index i = 0; i < u.size(); ++i) {
        // A NaN command (a diverged controller) is not a command: it becomes 0 V.
        double v = std::isfinite(u(i)) ? std::clamp(u(i), -sat, sat) : 0.0;
        if (limits_.slew_v_per_s && have_last_ && period > 0) {
            const double step = *limits_.slew_v_per_s * period;
            v = std::clamp(v, u_last_(i) - step, u_last_(i) + step);
        }
        u_(i) = v;
    }
    // The zero of a safe stop is never slew-limited: stopping comes first.
    if (u.isZero(0.0)) u_.setZero();
    u_last_ = u_;
    have_last_ = true;
    return from_hardware(hw_->write(t, period, u_));
}

RigStatus SafeRig::deactivate() { return from_hardware(hw_->deactivate()); }

}  // namespace fulcrum::core
