// `dieselmpc cycle`: a cycle's or the step/ramp case's exogenous-input CSV for `simulate --input`,
// denormalized against the calibration's full-load curve; prints the characteristic speeds used.
#pragma once

#include <string>

#include "dieselmpc/cycles/from_calibration.hpp"
#include "dieselmpc/cycles/scenario.hpp"

namespace dieselmpc::cycles {

// The shipped calibration folder (resources/calibration).
std::string default_calibration_dir();

struct CycleOptions {
  std::string scenario;  // whtc, ftp or step-ramp
  std::string calibration_dir = default_calibration_dir();
  double idle_rpm = kDefaultIdle_rpm;
  double step_s = kDefaultStep;
  double warmup_s = -1;            // < 0: the scenario's default
  std::string motoring = "curve";  // WHTC motoring torque: curve or forty
  std::string file;                // the cycle table (empty: the shipped one)
  std::string output;              // empty: <whtc|ftp|step_ramp>_inputs.csv
  bool quiet = false;
};

// Exit status 0; refused options are thrown as UsageError, file errors as they come.
int run(const CycleOptions& options);

}  // namespace dieselmpc::cycles
