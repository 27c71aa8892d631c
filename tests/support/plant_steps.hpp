#pragma once
// Small helpers the plant tests share: a one-input vector, and a classical RK4 step written
// out here, independent of the simulator's integrator (core/runtime/simulated_rig.cpp).
#include <Eigen/Dense>

#include "core/plants/plant.hpp"

namespace fulcrum::test {

inline Eigen::VectorXd u1(double u) { return Eigen::VectorXd::Constant(1, u); }

// x(t + dt) from x(t) with the input u held [V], by x + dt/6 (k1 + 2 k2 + 2 k3 + k4).
inline Eigen::VectorXd rk4_step(const core::Plant& p, const Eigen::VectorXd& x, double u, double dt) {
    const Eigen::VectorXd k1 = p.derivatives(x, u1(u));
    const Eigen::VectorXd k2 = p.derivatives(x + 0.5 * dt * k1, u1(u));
    const Eigen::VectorXd k3 = p.derivatives(x + 0.5 * dt * k2, u1(u));
    const Eigen::VectorXd k4 = p.derivatives(x + dt * k3, u1(u));
    return x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
}

}  // namespace fulcrum::test
