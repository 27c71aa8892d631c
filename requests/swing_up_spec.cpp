#include "requests/swing_up_spec.hpp"

#include <cmath>

#include "requests/design.hpp"
#include "requests/json_io.hpp"

namespace fulcrum::requests {


core::SwingUpConfig swing_up_from_json(const nlohmann::json& sj, const core::Plant& plant) {
    reject_unknown_keys(sj,
                        {"k_e", "a_max", "energy_ratio", "k_arm", "k_arm_dot", "release_deg", "max_catch_speed",
                         "voltage", "volts_per_accel", "backemf_v_per_rad_s"},
                        "controller.swing_up");
    core::SwingUpConfig su;
    auto param = [&](const char* name) {
        for (const auto& p : plant.parameters())
            if (p.name == name) return p.value;
        throw RequestError("controller.swing_up", "swing-up needs the plant parameter " + std::string(name), "value");
    };
    // Defaults: the QUBE swing-up of docs/models.md, "QUBE swing-up" (catch within 15 s from
    // hanging under +-10 V with the 2048-count encoders and the 50 rad/s high-pass filter).
    su.k_e = number_in(sj, "k_e", 1000.0, "controller.swing_up.k_e");
    su.a_max = number_in(sj, "a_max", 5.0, "controller.swing_up.a_max");
    su.energy_ratio = number_in(sj, "energy_ratio", 1.1, "controller.swing_up.energy_ratio");
    su.k_arm = number_in(sj, "k_arm", 3.0, "controller.swing_up.k_arm");
    su.k_arm_dot = number_in(sj, "k_arm_dot", 0.3, "controller.swing_up.k_arm_dot");
    su.release_rad = number_in(sj, "release_deg", 30.0, "controller.swing_up.release_deg") * M_PI / 180.0;
    su.max_catch_speed = number_in(sj, "max_catch_speed", 0.0, "controller.swing_up.max_catch_speed");
    if (!(su.k_e >= 0)) throw RequestError("controller.swing_up.k_e", "k_e must be >= 0", "value");
    if (!(su.a_max > 0)) throw RequestError("controller.swing_up.a_max", "a_max must be > 0 m/s^2", "value");
    if (!(su.energy_ratio > 0))
        throw RequestError("controller.swing_up.energy_ratio", "energy_ratio must be > 0", "value");
    if (su.release_rad < 0) throw RequestError("controller.swing_up.release_deg", "release_deg must be >= 0", "value");
    if (su.max_catch_speed < 0)
        throw RequestError("controller.swing_up.max_catch_speed", "max_catch_speed must be >= 0 rad/s", "value");
    if (sj.contains("voltage") && !sj["voltage"].is_string())
        throw RequestError("controller.swing_up.voltage", "voltage must be \"model\" or \"linear\"", "value");
    const std::string voltage = string_in(sj, "voltage", "model", "controller.swing_up.voltage");
    if (voltage == "model") su.voltage = core::SwingUpConfig::Voltage::model;
    else if (voltage == "linear") su.voltage = core::SwingUpConfig::Voltage::linear;
    else throw RequestError("controller.swing_up.voltage", "voltage must be \"model\" or \"linear\"", "value");
    su.arm_radius = param("L_r");
    // voltage = linear: the voltage for an arm-tip acceleration a is the torque
    // (J_r + m_p L_r^2) a / L_r through R_m / k_t, plus the back-EMF k_m arm_dot. 003 eq. (47)
    // writes R_m r m_r / k_m, the same with the arm as a point mass.
    const double J_axis = param("J_r") + param("m_p") * param("L_r") * param("L_r");
    su.volts_per_accel = number_in(sj, "volts_per_accel", param("R_m") * J_axis / (param("k_t") * param("L_r")),
                                   "controller.swing_up.volts_per_accel");
    su.backemf_v_per_rad_s = number_in(sj, "backemf_v_per_rad_s", param("k_m"), "controller.swing_up.backemf_v_per_rad_s");
    const double mp = param("m_p"), lc = param("L_p") / 2;
    su.J_pivot = param("J_p") + mp * lc * lc;  // parallel axes: COM inertia to the pivot
    su.mgl = mp * param("g") * lc;
    return su;
}

}  // namespace fulcrum::requests
