// The network's memory (weights file `input_lag` lines, docs/emissionsnn.md): an input through a first-order lag
// tau y' = x - y. One update, exact for an x that goes linearly from x0 to x1 over the interval h (x0 == x1: x held,
// as an FMU's input is over a Co-Simulation step). The training computes the lag of its 10 Hz samples with the
// same function, joining them linearly; the FMU holds its input over each step, which lags that by half a step
// (5 ms at the study's 10 ms). The ramp branch loses a few digits to cancellation when h << tau (2 at h = tau / 100),
// far below the data's noise.
#pragma once

#include <cmath>

namespace dieselmpc::nn {

// y at the end of an interval of h_s seconds, from y at its start; tau_s > 0, h_s >= 0.
inline double first_order_lag_step(double y, double x0, double x1, double h_s, double tau_s) {
  if (!(h_s > 0.0)) return y;  // no time has passed
  const double decay = std::exp(-h_s / tau_s);
  if (x0 == x1) return x1 + (y - x1) * decay;
  // Particular solution of the ramp x(t) = x0 + s t: x(t) - tau s; the rest decays with exp(-t / tau).
  const double slope_tau = (x1 - x0) / h_s * tau_s;
  return x1 - slope_tau + (y - x0 + slope_tau) * decay;
}

}  // namespace dieselmpc::nn
