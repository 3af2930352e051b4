#pragma once
// Exceptions of the DieselAirpath library. Every message names what failed and where.
#include <stdexcept>
#include <string>

namespace dieselmpc::airpath {

// Base of everything this library throws.
class AirpathError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A resource file (parameters, maps) is missing, malformed or incomplete; the message names file and line.
class ResourceFileError : public AirpathError {
 public:
  using AirpathError::AirpathError;
};

// An input is NaN or infinite, or a call is out of order (e.g. stepping backwards in time).
class InvalidInputError : public AirpathError {
 public:
  using AirpathError::AirpathError;
};

// CVODE failed. Carries CVODE's flag and its flag name; the message includes CVODE's own message and the time.
class SolverError : public AirpathError {
 public:
  SolverError(const std::string& what, int flag, std::string flag_name, double time_s)
      : AirpathError(what), flag_(flag), flag_name_(std::move(flag_name)), time_s_(time_s) {}
  int flag() const { return flag_; }
  const std::string& flag_name() const { return flag_name_; }
  double time_s() const { return time_s_; }

 private:
  int flag_;
  std::string flag_name_;
  double time_s_;
};

// The steady-state solver did not converge; the message names the operating point and the residual left.
class SteadyStateError : public AirpathError {
 public:
  using AirpathError::AirpathError;
};

}  // namespace dieselmpc::airpath
