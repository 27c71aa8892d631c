#pragma once
// The simulated rig of a run request, and its start state:
//   "model": "nonlinear" | "linear", "integrator": "rk4" | "dopri5", "substeps", "rtol",
//   "sensors": {"quantize", "ideal", "noise_std"}, "actuator": {"saturation_v": V | null},
//   "seed", "disturbances": [{"type", "t_s", "magnitude", "state"}], "x0": [...]
// Every error is a RequestError naming the field (docs/cli.md lists them and their ranges).
#include <Eigen/Dense>
#include <nlohmann/json.hpp>

#include "core/plants/plant.hpp"
#include "core/runtime/simulated_rig.hpp"
#include "requests/json_io.hpp"

namespace fulcrum::requests {

// The ranges checked (docs/cli.md): substeps a whole number in [1, 1000], rtol in [1e-12, 1),
// seed a whole number in [0, 2^32 - 1], actuator.saturation_v > 0 V, sensors.noise_std >= 0,
// disturbances[i].t_s >= 0 s.
extern const NumberRange kSubstepsRange, kRtolRange, kSeedRange, kSaturationRange, kNoiseRange,
    kDisturbanceTimeRange;

// x_op / u_op: the operating point the linear model (and the controller) is built at.
core::SimulatedRigConfig rig_config_from_json(const nlohmann::json& request, const core::Plant& plant,
                                              const Eigen::VectorXd& x_op, const Eigen::VectorXd& u_op);
// "x0" (finite, one entry per state), by default the operating point x_op.
Eigen::VectorXd x0_from_json(const nlohmann::json& request, const core::Plant& plant, const Eigen::VectorXd& x_op);

// The index of the state named by j (a string); RequestError(field) listing the names.
Eigen::Index state_index(const core::Plant& plant, const nlohmann::json& j, const std::string& field);

}  // namespace fulcrum::requests
