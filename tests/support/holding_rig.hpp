#pragma once
// A rig in front of another rig (the simulator) that holds chosen reads: the read at index k
// (counting reads from 0) in `holds` reports held() and repeats the measurement before it, as a
// serial rig does for a sample lost on its line. The rig behind it still reads (its model runs
// on); everything else goes to it.
#include <memory>
#include <set>

#include "core/runtime/rig.hpp"

namespace fulcrum::test {

class HoldingRig final : public core::Rig {
public:
    HoldingRig(std::unique_ptr<core::Rig> inner, std::set<long> holds)
        : inner_(std::move(inner)), holds_(std::move(holds)) {}

    const std::vector<core::Channel>& measured_channels() const override { return inner_->measured_channels(); }
    const std::vector<core::Channel>& command_channels() const override { return inner_->command_channels(); }
    core::RigStatus configure() override { return inner_->configure(); }
    core::RigStatus activate() override { return inner_->activate(); }
    core::RigStatus read(double t, double period) override {
        const core::RigStatus s = inner_->read(t, period);
        if (s != core::RigStatus::ok) return s;
        held_ = holds_.count(reads_++) > 0 && y_.size() != 0;  // the first read has nothing to repeat
        if (!held_) y_ = inner_->measurements();
        return s;
    }
    core::RigStatus write(double t, double period, const Eigen::VectorXd& u) override {
        return inner_->write(t, period, u);
    }
    core::RigStatus deactivate() override { return inner_->deactivate(); }
    const Eigen::VectorXd& measurements() const override { return y_; }
    const Eigen::VectorXd& applied() const override { return inner_->applied(); }
    const Eigen::VectorXd* true_state() const override { return inner_->true_state(); }
    const std::string& last_error() const override { return inner_->last_error(); }
    bool held() const override { return held_; }

private:
    std::unique_ptr<core::Rig> inner_;
    std::set<long> holds_;
    long reads_ = 0;
    bool held_ = false;
    Eigen::VectorXd y_;
};

}  // namespace fulcrum::test
