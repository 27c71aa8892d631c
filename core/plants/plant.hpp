#pragma once
// A plant: the nonlinear model of one lab rig, as the simulator, the designers and the
// metrics see it. Integrators, observers and metrics depend only on this interface.
//   dx/dt = f(x, u)          x: states in SI units (m, rad, m/s, rad/s); u: motor voltage [V]
//   linearize(x0, u0) = (df/dx, df/du) at (x0, u0), by automatic differentiation
// Angles follow the team's conventions: seesaw theta = 0 level; rotary pendulum = 0 upright,
// wrapped to (-pi, pi].
#include <Eigen/Dense>
#include <complex>
#include <unsupported/Eigen/AutoDiff>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "core/control/state_space.hpp"

namespace fulcrum::core {

struct PlantParameter {
    std::string name;         // as in the spec's "params" ("m_c", "b_p", ...)
    double value;             // SI
    std::string unit;         // "kg", "m", "N s/m", ...
    std::string description;  // one line, with the seed section it comes from
};

// A start state the dashboard and scripts offer ("seed": the seed report's start).
struct StartPreset {
    std::string id;     // "seed", "zero", "down", "tilt"
    std::string label;  // button text
    std::string title;  // one line: where it comes from
    Eigen::VectorXd x0; // state units
};

// A check that defines success on this rig: pass when the metric is defined and below the
// threshold. metric: "balance_time_s", "deviation_index" (keys of the metrics block), or
// "limits.<state>" (max |state| after t_b, in degrees).
struct SuccessCheck {
    std::string id;      // "balance_time", "deviation_index", "limits.arm"
    std::string label;   // "t_b < 5 s"
    std::string metric;
    double threshold;    // in `unit`
    std::string unit;    // "s", "rad", "deg"
    std::string source;  // "seed 000 specification"
};

// What the rest of the product needs to know about a plant, declared by the plant itself so
// that no other layer (request parsing, server, browser) branches on its id.
// Where a state can start: outside [min, max] the rig cannot be (an end stop, the ground). A
// start state outside is refused, not clamped (the simulator would otherwise start it at the
// stop without a word).
struct StateRange {
    Eigen::Index state = 0;
    double min = 0.0, max = 0.0;  // in the state's unit
    std::string what;             // "the cart's travel between its end stops"
};

struct PlantFacts {
    std::vector<Eigen::Index> wrapped_states;  // angles wrapped to (-pi, pi] (controller errors too)
    bool catch_applies = false;                // balance near upright only (rotary rigs)
    double default_catch_deg = 0.0;            // the catch range offered with swing-up [deg]
    bool swing_up = false;                     // an energy swing-up exists for this model
    std::string swing_up_reason;               // why not, when it does not
    std::vector<std::complex<double>> default_poles;     // the pole editor's start [1/s]
    Eigen::VectorXd default_Q_diag;                      // the LQR editor's start
    double default_R = 1.0;
    std::vector<std::complex<double>> default_observer_poles;
    std::vector<StartPreset> presets;          // first is the default start
    std::vector<SuccessCheck> checks;
    std::string schematic;                     // the dashboard's drawing ("" = generic)
    // The hardware drivers this plant's real rig is reached by ("serial": the Arduino
    // firmware of drivers/arduino/), and the safety envelope a run on it stops outside of:
    // {measured state, |limit| in deg}.
    std::vector<std::string> drivers;
    std::vector<std::pair<std::string, double>> safety_envelope_deg;
    std::vector<StateRange> start_ranges;      // none: any finite start
};

// Identification's scalar (core/identify): a value and its derivatives along up to
// kMaxSensitivities directions (the estimated parameters and initial states), forward mode,
// stored inline (no heap in the simulation's inner loop).
constexpr int kMaxSensitivities = 16;
using Sensitivity = Eigen::AutoDiffScalar<Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxSensitivities, 1>>;

class Plant {
public:
    virtual ~Plant() = default;

    virtual std::string id() const = 0;    // "seesaw", "qube", "furuta"
    virtual std::string name() const = 0;  // "Quanser SEESAW-E with IP02 cart"
    virtual Eigen::Index n() const = 0;
    virtual Eigen::Index m() const { return 1; }
    virtual std::vector<std::string> state_names() const = 0;   // "x_c", "theta", ...
    virtual std::vector<std::string> state_units() const = 0;   // "m", "rad", "m/s", "rad/s"
    virtual std::string balanced_signal() const = 0;            // "theta" or "pendulum"

    // dx/dt, with the rig's hard constraints that are active at x (seesaw ground contact,
    // end stops) acting as constraint forces. u is the voltage at the motor terminals.
    virtual Eigen::VectorXd derivatives(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const = 0;
    // The same without allocating, for the integrators' inner loop: dx is resized to n once.
    // Plants override it where derivatives() would allocate.
    virtual void derivatives_into(const Eigen::VectorXd& x, const Eigen::VectorXd& u, Eigen::VectorXd& dx) const {
        dx = derivatives(x, u);
    }
    // The smooth model's Jacobians at (x0, u0) (constraints inactive), exact to rounding.
    virtual StateSpace linearize(const Eigen::VectorXd& x0, const Eigen::VectorXd& u0) const = 0;
    // Total mechanical energy [J]; constant along trajectories with dampings and input at zero.
    virtual double energy(const Eigen::VectorXd& x) const = 0;
    // After each integration step: inelastic contacts (position clamped, velocity into the
    // stop zeroed), angle wrapping. Must be idempotent.
    virtual void enforce_limits(Eigen::VectorXd& x) const = 0;

    // "upright" for all; "downright" for the rotary pendulums. ValueError("operating_point").
    virtual std::vector<std::string> operating_points() const = 0;
    virtual Eigen::VectorXd operating_point(const std::string& name) const = 0;

    // Parameters by name; set_parameter throws ValueError("params.<name>") for an unknown name
    // (the message lists the known ones) or a non-finite / out-of-domain value.
    virtual std::vector<PlantParameter> parameters() const = 0;
    virtual void set_parameter(const std::string& name, double value) = 0;

    // Sensors: which states the rig measures (indices into x) and the quantization step of
    // each [state units per count]; 0 means not quantized.
    virtual std::vector<Eigen::Index> measured_states() const = 0;
    virtual Eigen::VectorXd quantization_steps() const = 0;
    // Actuator: the rig's own input path after the console's saturation (PWM resolution and
    // minimum offset on the Arduino, motor dead zone on the QUBE when enabled). Identity by default.
    virtual Eigen::VectorXd actuate(const Eigen::VectorXd& u_volts) const { return u_volts; }
    // The same in place, for the simulator's loop; plants with an input path override
    // actuate() and inherit this, plants without one cost nothing here.
    virtual void actuate_in_place(Eigen::VectorXd& u_volts) const {
        if (has_input_path()) u_volts = actuate(u_volts);
    }
    virtual bool has_input_path() const { return false; }
    virtual double default_saturation_v() const = 0;

    virtual PlantFacts facts() const = 0;

    // Identification (core/identify): dx/dt = f(x, u; theta) of the smooth model on
    // sensitivities, with theta = every parameter in parameters() order (n() entries in x and
    // dx). The rig's input path (actuate) and its hard constraints are not part of it. Plants
    // that offer it return "" from sensitivity_unsupported(); the default says why not and
    // derivatives_sensitive throws ValueError("plant") with that reason.
    virtual std::string sensitivity_unsupported() const {
        return "the " + id() + " model is not written on a differentiable scalar in its parameters";
    }
    virtual void derivatives_sensitive(const Sensitivity* x, const Sensitivity& u, const Sensitivity* theta,
                                       Sensitivity* dx) const;

    virtual std::unique_ptr<Plant> clone() const = 0;
};

// Angle wrapped to (-pi, pi]: std::remainder gives [-pi, pi] and -pi moves to +pi, so a second
// call changes nothing. Rotary pendulum angles and controller errors both use it.
double wrap_pi(double a);

// The max |state| limits in degrees that a plant's "limits.<state>" checks read.
std::vector<std::pair<std::string, double>> limit_checks_deg(const PlantFacts& facts);

}  // namespace fulcrum::core
