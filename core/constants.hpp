#pragma once
// The numbers every layer spells the same: pi, a degree in radians, infinity.
#include <limits>

namespace fulcrum {

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kDegree = kPi / 180.0;  // [rad]
inline constexpr double kInf = std::numeric_limits<double>::infinity();

}  // namespace fulcrum
