#pragma once
// The simulated rig of a run request, and its start state:
//   "model": "nonlinear" | "linear", "integrator": "rk4" | "dopri5", "substeps", "rtol",
//   "sensors": {"quantize", "ideal", "noise_std"}, "actuator": {"saturation_v": V | null},
//   "seed", "disturbances": [{"type", "t_s", "magnitude", "state"}], "x0": [...]
// Every error is a RequestError naming the field (docs/cli.md lists them).
#include <Eigen/Dense>
#include <nlohmann/json.hpp>

#include "core/plants/plant.hpp"
#include "core/runtime/simulated_rig.hpp"

namespace fulcrum::requests {

// x_op / u_op: the operating point the linear model (and the controller) is built at.
core::SimulatedRigConfig rig_config_from_json(const nlohmann::json& request, const core::Plant& plant,
                                              const Eigen::VectorXd& x_op, const Eigen::VectorXd& u_op);
// "x0", by default the operating point x_op.
Eigen::VectorXd x0_from_json(const nlohmann::json& request, const core::Plant& plant, const Eigen::VectorXd& x_op);

// The index of the state named by j (a string); RequestError(field) listing the names.
Eigen::Index state_index(const core::Plant& plant, const nlohmann::json& j, const std::string& field);
// A finite number at j[key], or fallback when absent / null.
double number_in(const nlohmann::json& j, const std::string& key, double fallback, const std::string& field);

}  // namespace fulcrum::requests
