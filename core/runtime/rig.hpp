#pragma once
// A rig: what the control loop reads measurements from and writes commands to. The simulator
// is one rig; the serial (Arduino) and DAQ (Quanser HIL) rigs are others (drivers/).
//
// The shape is ros2_control's hardware interface in miniature:
//   configure()   check the hardware (or model), allocate everything the loop will need
//   activate()    ready to take commands (motor amplifier enabled); commands are zero
//   read(t, period)       measure the channels at loop time t [s]; period = dt [s]
//   write(t, period, u)   apply the command u [V] from t until the next write
//   deactivate()  command zero, amplifier off; the rig is safe to leave alone
// read, write and deactivate return a RigStatus and never throw: they are the real-time path
// (a driver's failure is a status, with last_error() saying what happened). configure and
// activate may take their time, and return a status too.
//
// One owner, never copied: a rig holds a device (or a model with its state). The loop holds it
// through RigSession (control_loop.hpp), which guarantees that the last command the rig gets
// on every way out of a run is zero, followed by deactivate().
#include <Eigen/Dense>
#include <string>
#include <vector>

#include "core/runtime/sample_layout.hpp"

namespace fulcrum::core {

// Who found the fault behind the last non-ok status: the device itself (its watchdog, its own
// limit latch: it reported the fault) or this machine's driver (a lost link, a stalled device
// clock, a sequence fault, a CRC burst, malformed frames: the host saw it on the line).
enum class FaultOrigin { none, device, host };
const char* to_string(FaultOrigin origin);

enum class RigStatus {
    ok,
    error,       // the device failed (last_error() says how); the loop stops the run
    timeout,     // no answer in time (a serial rig that stopped talking)
    not_active,  // read/write before activate() or after deactivate()
};
const char* to_string(RigStatus status);

class Rig {
public:
    Rig() = default;
    virtual ~Rig() = default;
    Rig(const Rig&) = delete;
    Rig& operator=(const Rig&) = delete;

    // What the rig measures and what it takes, named, with units. Fixed from construction.
    virtual const std::vector<Channel>& measured_channels() const = 0;
    virtual const std::vector<Channel>& command_channels() const = 0;

    virtual RigStatus configure() = 0;
    virtual RigStatus activate() = 0;
    virtual RigStatus read(double t, double period) = 0;
    virtual RigStatus write(double t, double period, const Eigen::VectorXd& u) = 0;
    virtual RigStatus deactivate() = 0;

    // The last measurement (measured_channels() order) and the command really applied by the
    // last write (after the console's saturation and the rig's own input path), valid until
    // the next read / write.
    virtual const Eigen::VectorXd& measurements() const = 0;
    virtual const Eigen::VectorXd& applied() const = 0;
    // The true state, for rigs that know it (a simulator); nullptr for hardware.
    virtual const Eigen::VectorXd* true_state() const { return nullptr; }
    // True when read() blocks until the hardware's next sample (a Quanser board's task, a
    // microcontroller's timer tick): the loop then takes its pace from the rig (RigPacedClock).
    virtual bool paces_itself() const { return false; }
    // For a rig that paces itself: how long the sample the last read() returned had been
    // waiting on this machine (received, not yet read) [s]; 0 when read() waited for it.
    virtual double sample_age_s() const { return 0.0; }
    // What the last non-ok status was about; empty when none.
    virtual const std::string& last_error() const = 0;
    // Who found it (a driver that knows tells; anything else counts as the host's finding).
    virtual FaultOrigin fault_origin() const { return FaultOrigin::host; }
    // True when the last read() had no new sample for its loop sample (one lost on the line):
    // measurements() then repeat the sample before, and the row is stored marked held (not
    // measured). A simulator never holds.
    virtual bool held() const { return false; }
};

}  // namespace fulcrum::core
