#pragma once
// A rig in front of another rig (the simulator) that keeps every command it is given and can
// fail on purpose: the safe-stop tests check the last command a rig received on each way out
// of a run. Everything else goes to the real rig behind it.
#include <atomic>
#include <memory>
#include <mutex>
#include <vector>

#include "core/runtime/rig.hpp"

namespace fulcrum::test {

// What a RecordingRig saw; shared, so that a test can read it after the run (and the rig
// with it) is gone.
struct RigJournal {
    mutable std::mutex mutex;
    std::vector<Eigen::VectorXd> commands;
    bool active = false;
    int deactivations = 0;
};

class RecordingRig final : public core::Rig {
public:
    explicit RecordingRig(std::unique_ptr<core::Rig> inner,
                          std::shared_ptr<RigJournal> journal = std::make_shared<RigJournal>())
        : inner_(std::move(inner)), journal_(std::move(journal)) {}
    const std::shared_ptr<RigJournal>& journal() const { return journal_; }

    // Fault injection: the read at sample index `k` (counting reads from 0) returns `status`.
    void fail_read_at(long k, core::RigStatus status) {
        fail_read_at_ = k;
        fail_status_ = status;
    }

    const std::vector<core::Channel>& measured_channels() const override { return inner_->measured_channels(); }
    const std::vector<core::Channel>& command_channels() const override { return inner_->command_channels(); }
    core::RigStatus configure() override { return inner_->configure(); }
    core::RigStatus activate() override {
        std::lock_guard<std::mutex> lock(journal_->mutex);
        journal_->active = true;
        return inner_->activate();
    }
    core::RigStatus read(double t, double period) override {
        if (reads_++ == fail_read_at_) {
            error_ = "injected read failure";
            return fail_status_;
        }
        return inner_->read(t, period);
    }
    core::RigStatus write(double t, double period, const Eigen::VectorXd& u) override {
        {
            std::lock_guard<std::mutex> lock(journal_->mutex);
            journal_->commands.push_back(u);
        }
        return inner_->write(t, period, u);
    }
    core::RigStatus deactivate() override {
        std::lock_guard<std::mutex> lock(journal_->mutex);
        journal_->active = false;
        ++journal_->deactivations;
        return inner_->deactivate();
    }
    const Eigen::VectorXd& measurements() const override { return inner_->measurements(); }
    const Eigen::VectorXd& applied() const override { return inner_->applied(); }
    const Eigen::VectorXd* true_state() const override { return inner_->true_state(); }
    const std::string& last_error() const override { return error_.empty() ? inner_->last_error() : error_; }
    bool held() const override { return inner_->held(); }

    // Thread-safe snapshots (the run may be on another thread).
    std::vector<Eigen::VectorXd> commands() const {
        std::lock_guard<std::mutex> lock(journal_->mutex);
        return journal_->commands;
    }
    bool active() const {
        std::lock_guard<std::mutex> lock(journal_->mutex);
        return journal_->active;
    }
    int deactivations() const {
        std::lock_guard<std::mutex> lock(journal_->mutex);
        return journal_->deactivations;
    }

private:
    std::unique_ptr<core::Rig> inner_;
    std::shared_ptr<RigJournal> journal_;
    long reads_ = 0, fail_read_at_ = -1;
    core::RigStatus fail_status_ = core::RigStatus::error;
    std::string error_;
};

}  // namespace fulcrum::test
