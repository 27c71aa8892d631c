#include "core/runtime/excitation.hpp"

#include <cmath>

#include "core/constants.hpp"
#include "core/control/checks.hpp"
#include "core/control/errors.hpp"

namespace fulcrum::core {

namespace {

// Feedback taps of maximal-length Fibonacci LFSRs, n = 3..20 (the exponents of a primitive
// polynomial x^n + ... + 1; e.g. Xilinx XAPP052's table). tests/core/runtime/excitation_test
// checks each period is 2^n - 1, so a wrong entry cannot pass.
const std::vector<std::vector<int>> kTaps = {
    {3, 2},  {4, 3},  {5, 3},          {6, 5},          {7, 6},  {8, 6, 5, 4}, {9, 5},  {10, 7},
    {11, 9}, {12, 11, 10, 4}, {13, 12, 11, 8}, {14, 13, 12, 2}, {15, 14}, {16, 15, 13, 4}, {17, 14}, {18, 11},
    {19, 18, 17, 14}, {20, 17}};

constexpr double kPrbsBandFactor = 0.443;  // sinc^2(f T) is 3 dB down at f T = 0.443

void require(bool ok, const char* field, const std::string& why) {
    if (!ok) throw ValueError(field, why);
}

}  // namespace

const char* to_string(SignalShape::Kind kind) {
    switch (kind) {
        case SignalShape::Kind::step: return "step";
        case SignalShape::Kind::square: return "square";
        case SignalShape::Kind::sine: return "sine";
        case SignalShape::Kind::chirp: return "chirp";
        case SignalShape::Kind::prbs: return "prbs";
    }
    return "?";
}

std::vector<std::uint8_t> Excitation::ml_sequence(int n, std::uint32_t seed) {
    require(n >= 3 && n <= 20, "order", "a PRBS register has 3 to 20 stages, got " + std::to_string(n));
    const std::vector<int>& taps = kTaps[static_cast<std::size_t>(n - 3)];
    const std::uint32_t mask = (1u << n) - 1u;
    std::uint32_t reg = seed & mask;
    if (reg == 0) reg = 1;  // the all-zero state is the one a XOR register never leaves
    std::vector<std::uint8_t> out(mask);
    for (std::uint32_t k = 0; k < mask; ++k) {
        out[k] = static_cast<std::uint8_t>(reg & 1u);
        std::uint32_t fb = 0;
        for (int t : taps) fb ^= (reg >> (n - t)) & 1u;
        reg = (reg >> 1) | (fb << (n - 1));
    }
    return out;
}

Excitation::Excitation(const SignalShape& s) : shape_(s) {
    require(std::isfinite(s.amplitude) && std::isfinite(s.offset), "amplitude", "the amplitude and offset must be finite");
    require(std::isfinite(s.t_start_s) && s.t_start_s >= 0.0, "t_start_s", "t_start_s must be >= 0 s");
    require(s.duration_s > 0.0, "duration_s", "duration_s must be > 0 s (none: for ever)");
    switch (s.kind) {
        case SignalShape::Kind::step: break;
        case SignalShape::Kind::square:
        case SignalShape::Kind::sine:
            require(std::isfinite(s.period_s) && s.period_s > 0.0, "period_s", "period_s must be > 0 s");
            break;
        case SignalShape::Kind::chirp:
            require(std::isfinite(s.f0_hz) && s.f0_hz > 0.0, "f0_hz", "a chirp starts at f0_hz > 0 Hz");
            require(std::isfinite(s.f1_hz) && s.f1_hz > 0.0, "f1_hz", "a chirp ends at f1_hz > 0 Hz");
            require(std::isfinite(s.sweep_s) && s.sweep_s > 0.0, "sweep_s", "a chirp sweeps over sweep_s > 0 s");
            break;
        case SignalShape::Kind::prbs: {
            require(std::isfinite(s.f_high_hz) && s.f_high_hz > 0.0, "f_high_hz", "a PRBS band ends at f_high_hz > 0 Hz");
            require(std::isfinite(s.f_low_hz) && s.f_low_hz > 0.0 && s.f_low_hz < s.f_high_hz, "f_low_hz",
                    "a PRBS band starts at 0 < f_low_hz < f_high_hz = " + format_number(s.f_high_hz) + " Hz");
            clock_s_ = kPrbsBandFactor / s.f_high_hz;
            order_ = 3;
            while (order_ < 20 && static_cast<double>((1u << order_) - 1u) * clock_s_ < 1.0 / s.f_low_hz) ++order_;
            require(static_cast<double>((1u << order_) - 1u) * clock_s_ >= 1.0 / s.f_low_hz, "f_low_hz",
                    "the band [" + format_number(s.f_low_hz) + ", " + format_number(s.f_high_hz) +
                        "] Hz is wider than a 20-stage register spans (2^20 - 1 clocks): raise f_low_hz");
            bits_ = std::make_shared<const std::vector<std::uint8_t>>(ml_sequence(order_, s.seed));
            break;
        }
    }
}

double Excitation::value(double t) const {
    const SignalShape& s = shape_;
    if (t < s.t_start_s) return 0.0;
    const double tau = t - s.t_start_s;
    if (tau >= s.duration_s) return 0.0;
    switch (s.kind) {
        case SignalShape::Kind::step: return s.offset + s.amplitude;
        case SignalShape::Kind::square:
            return s.offset + (std::fmod(tau, s.period_s) < 0.5 * s.period_s ? s.amplitude : -s.amplitude);
        case SignalShape::Kind::sine: return s.offset + s.amplitude * std::sin(2.0 * kPi * tau / s.period_s);
        case SignalShape::Kind::chirp: {
            const double S = s.sweep_s, u = std::fmod(tau, S);
            double phase;
            if (s.log_sweep && s.f1_hz != s.f0_hz) {
                const double k = s.f1_hz / s.f0_hz;
                phase = 2.0 * kPi * s.f0_hz * S * (std::pow(k, u / S) - 1.0) / std::log(k);
            } else {
                phase = 2.0 * kPi * (s.f0_hz * u + (s.f1_hz - s.f0_hz) * u * u / (2.0 * S));
            }
            return s.offset + s.amplitude * std::sin(phase);
        }
        case SignalShape::Kind::prbs: {
            const std::size_t N = bits_->size();
            // A small tolerance so that t = k clock_s, computed as k * dt, falls in clock k.
            const auto k = static_cast<std::size_t>(std::floor(tau / clock_s_ + 1e-9)) % N;
            return s.offset + ((*bits_)[k] ? s.amplitude : -s.amplitude);
        }
    }
    return 0.0;
}

}  // namespace fulcrum::core
