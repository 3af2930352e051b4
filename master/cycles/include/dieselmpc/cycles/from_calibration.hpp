// The calibration's tables (lib/calibration: dieselmpc/calibration/tables.hpp, written by `dieselmpc calibrate`) as the
// EngineCurves and FuelMap the denormalization uses. Header-only; link dmpc_calibration.
#pragma once

#include <memory>

#include "dieselmpc/calibration/tables.hpp"
#include "dieselmpc/cycles/engine_curves.hpp"

namespace dieselmpc::cycles {

inline constexpr double kDefaultIdle_rpm = 600.0;

// The curves over the calibration's speed range (the plant's); the tables are shared, not copied per call.
inline EngineCurves engine_curves(std::shared_ptr<const calibrate::FullLoadCurve> curve,
                                  double n_idle_rpm = kDefaultIdle_rpm) {
  EngineCurves e;
  e.M_max_Nm = [curve](double n) { return curve->M_max_Nm(n); };
  e.M_motoring_Nm = [curve](double n) { return curve->motoring_torque_Nm(n); };
  e.n_min_rpm = curve->N_e_min_rpm();
  e.n_max_rpm = curve->N_e_max_rpm();
  e.n_idle_rpm = n_idle_rpm;
  return e;
}

inline FuelMap fuel_map(std::shared_ptr<const calibrate::TorqueFuelMap> map) {
  FuelMap f;
  f.fuel_for_torque_mg = [map](double n, double M) { return map->fuel_for_torque_mg(n, M); };
  f.torque_Nm = [map](double n, double w) { return map->torque_Nm(n, w); };
  return f;
}

}  // namespace dieselmpc::cycles
