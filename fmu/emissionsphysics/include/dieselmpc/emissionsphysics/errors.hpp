#pragma once
// Exceptions of the EmissionsPhysics library. Every message names the variable, its value, the range it
// must lie in and where the call came from (the caller's context string, e.g. "t = 3.2 s").
#include <stdexcept>
#include <string>
#include <string_view>

namespace dieselmpc::emissionsphysics {

class EmissionsPhysicsError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// An input signal is NaN, infinite or outside the range the model is defined on.
class InvalidInputError : public EmissionsPhysicsError {
 public:
  using EmissionsPhysicsError::EmissionsPhysicsError;
};

// A parameter (model constant, sensor setting) is non-finite or physically impossible.
class InvalidParameterError : public EmissionsPhysicsError {
 public:
  using EmissionsPhysicsError::EmissionsPhysicsError;
};

// A call out of order (time going backwards) or a saved state that does not fit.
class UsageError : public EmissionsPhysicsError {
 public:
  using EmissionsPhysicsError::EmissionsPhysicsError;
};

namespace detail {
// Throws InvalidInputError unless lo <= value <= hi and value is finite.
void require_in_range(std::string_view component, std::string_view name, double value, double lo, double hi,
                      std::string_view unit, std::string_view where);
// Throws InvalidInputError unless value is finite.
void require_finite(std::string_view component, std::string_view name, double value, std::string_view where);
// Throws InvalidParameterError unless value is finite and > 0 (or >= 0 with allow_zero).
void require_positive_parameter(std::string_view component, std::string_view name, double value,
                                bool allow_zero = false);
std::string format_number(double v);
}  // namespace detail

}  // namespace dieselmpc::emissionsphysics
