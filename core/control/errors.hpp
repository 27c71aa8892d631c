#pragma once
// Typed exceptions of fulcrum::core. The core never prints and never exits:
// every failure is one of these, carrying the name of the offending input
// (`field`, e.g. "Q", "model.B", "poles") and a message that says what to change.
#include <stdexcept>
#include <string>
#include <utility>

namespace fulcrum::core {

class Error : public std::runtime_error {
public:
    Error(std::string field, const std::string& message)
        : std::runtime_error(message), field_(std::move(field)) {}
    // Name of the input that caused the error ("" when no single input is at fault).
    const std::string& field() const noexcept { return field_; }

private:
    std::string field_;
};

// A matrix has the wrong shape, or sizes do not agree (B has 3 rows but A is 4x4).
class DimensionError : public Error { using Error::Error; };
// A number is NaN or infinite.
class NonFiniteError : public Error { using Error::Error; };
// A parameter is out of its domain (Ts <= 0, unknown method name, ...).
class ValueError : public Error { using Error::Error; };
// A weight matrix is not symmetric, not positive (semi)definite.
class WeightError : public Error { using Error::Error; };
// (A, B) has an uncontrollable mode where the method needs it controllable.
class NotControllableError : public Error { using Error::Error; };
// (A, B) has an uncontrollable mode that is not stable.
class NotStabilizableError : public Error { using Error::Error; };
// (Q, A) or (C, A) has an unobservable mode that is not stable.
class NotDetectableError : public Error { using Error::Error; };
// The Riccati equation has no stabilizing solution or the solve failed its residual check.
class RiccatiError : public Error { using Error::Error; };
// A requested pole set is unusable (not closed under conjugation, wrong count, ...).
class PoleError : public Error { using Error::Error; };

}  // namespace fulcrum::core
