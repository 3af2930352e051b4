// A full-load curve whose characteristic speeds follow in closed form (the expected values in the tests
// are these formulas, not our code's output):
//   500..1300 rpm  constant torque 2000 N.m
//   1300..1700 rpm power linear from P(1300) = 2000 N.m * 1300 rpm to 300 kW
//   1700..2000 rpm power linear from 300 kW down to 150 kW
// Motoring torque -(100 + 0.1 n) N.m; idle 600 rpm.
#pragma once

#include <cmath>
#include <numbers>

#include "dieselmpc/cycles/engine_curves.hpp"

namespace dieselmpc::cycles::testing {

inline constexpr double kW_per_Nm_rpm = std::numbers::pi / 30.0 / 1000.0;
inline const double kP1300_kW = 2000.0 * 1300.0 * kW_per_Nm_rpm;

inline double synthetic_power_kW(double n) {
  if (n <= 1300) return 2000.0 * n * kW_per_Nm_rpm;
  if (n <= 1700) return kP1300_kW + (300.0 - kP1300_kW) * (n - 1300.0) / 400.0;
  return 300.0 - 0.5 * (n - 1700.0);
}

inline EngineCurves synthetic_engine() {
  EngineCurves e;
  e.M_max_Nm = [](double n) { return synthetic_power_kW(n) / (n * kW_per_Nm_rpm); };
  e.M_motoring_Nm = [](double n) { return -(100.0 + 0.1 * n); };
  e.n_min_rpm = 500;
  e.n_max_rpm = 2000;
  e.n_idle_rpm = 600;
  return e;
}

// Fuel linear in torque above motoring: w = 0.1 mg/N.m * (M - M_mot(n)); its inverse for torque_Nm.
inline FuelMap linear_fuel_map() {
  FuelMap m;
  m.fuel_for_torque_mg = [](double n, double M) { return std::max(0.0, 0.1 * (M + 100.0 + 0.1 * n)); };
  m.torque_Nm = [](double n, double w) { return 10.0 * w - (100.0 + 0.1 * n); };
  return m;
}

}  // namespace dieselmpc::cycles::testing
