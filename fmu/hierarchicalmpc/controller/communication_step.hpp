#pragma once
// Which communication steps the controller FMU accepts: a divisor or a multiple of each sample time, so
// that every sample instant is a communication point (or every communication point a sample instant).
#include <string>

namespace dieselmpc::hierarchicalmpc {

struct StepCheck {
  bool ok = false;
  bool coarser_than_airpath = false;  // h > Ts_airpath: the inner loop runs once per communication step
  std::string message;                // why not, when !ok
};

// Relative tolerance 1e-6 on the integer ratios (absorbs decimal steps like 0.01 against 0.05).
StepCheck check_communication_step(double h_s, double Ts_airpath_s, double Ts_empc_s);

}  // namespace dieselmpc::hierarchicalmpc
