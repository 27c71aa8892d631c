#pragma once
// Test signals for references and for identification inputs (seed 003 section 4.2: square,
// sine, chirp and PRBS excitations of the QUBE; MATLAB's idinput). All are 0 before
// t_start_s and after t_start_s + duration_s; tau = t - t_start_s [s]:
//   step    offset + A
//   square  offset + A for the first half of each period_s, offset - A for the second
//   sine    offset + A sin(2 pi tau / period_s)
//   chirp   offset + A sin(phi(tau mod sweep_s)), the frequency swept from f0_hz to f1_hz over
//           sweep_s and again: linear  phi = 2 pi (f0 tau + (f1 - f0) tau^2 / (2 S)),
//           logarithmic phi = 2 pi f0 S (k^(tau/S) - 1) / ln k,  k = f1 / f0
//   prbs    offset +/- A from a maximal-length linear feedback shift register (a Fibonacci
//           LFSR, period 2^n - 1 clocks), clocked every clock_s. For a band [f_low, f_high]:
//           clock_s = 0.443 / f_high (a PRBS's spectrum, sinc^2(f clock_s), is 3 dB down at
//           0.443 / clock_s) and the order n (3..20) the smallest whose period
//           (2^n - 1) clock_s is at least 1 / f_low (its lowest frequency). `seed` sets the
//           register's start (its low n bits; all zero is taken as 1): another phase of the
//           same sequence.
// Units: A and offset in the signal's unit (a state's for a reference, V for an input).
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

namespace fulcrum::core {

struct SignalShape {
    enum class Kind { step, square, sine, chirp, prbs };
    Kind kind = Kind::step;
    double amplitude = 0.0;
    double offset = 0.0;
    double t_start_s = 0.0;
    double duration_s = std::numeric_limits<double>::infinity();
    double period_s = 1.0;                        // square, sine
    double f0_hz = 0.1, f1_hz = 10.0;             // chirp: start and end frequency
    double sweep_s = 10.0;                        // chirp: one sweep
    bool log_sweep = false;                       // chirp: logarithmic instead of linear
    double f_low_hz = 0.1, f_high_hz = 10.0;      // prbs: the band
    std::uint32_t seed = 1;                       // prbs
};

const char* to_string(SignalShape::Kind kind);

class Excitation {
public:
    Excitation() = default;
    // Throws ValueError naming "period_s", "f0_hz", "f1_hz", "sweep_s", "f_low_hz",
    // "f_high_hz", "duration_s", "t_start_s", "amplitude" for values it cannot make a signal of.
    explicit Excitation(const SignalShape& shape);

    double value(double t) const;
    const SignalShape& shape() const { return shape_; }
    // prbs: the register's order n, the clock and the sequence's period (2^n - 1) clock_s.
    int prbs_order() const { return order_; }
    double prbs_clock_s() const { return clock_s_; }
    double prbs_period_s() const { return clock_s_ * static_cast<double>(bits_ ? bits_->size() : 0); }
    // The maximal-length sequence of an n-stage register from `seed` (0/1 bits, 2^n - 1 of
    // them), n in [3, 20].
    static std::vector<std::uint8_t> ml_sequence(int n, std::uint32_t seed);

private:
    SignalShape shape_;
    int order_ = 0;
    double clock_s_ = 0.0;
    std::shared_ptr<const std::vector<std::uint8_t>> bits_;  // shared by copies
};

}  // namespace fulcrum::core
