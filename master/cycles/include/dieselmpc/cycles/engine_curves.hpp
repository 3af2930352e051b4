// What the denormalization needs to know about the engine: its full-load and closed-throttle
// (motoring) torque curves over the speed range it runs in, and the torque -> fuel map.
//
// Function objects, so that any source plugs in: the calibration's FullLoadCurve / TorqueFuelMap
// (master/calibrate), a vendor's measured curves, or a hand-made curve in a test.
#pragma once

#include <functional>

namespace dieselmpc::cycles {

struct EngineCurves {
  std::function<double(double N_e_rpm)> M_max_Nm;        // full-load brake torque
  std::function<double(double N_e_rpm)> M_motoring_Nm;   // closed-throttle torque, zero fuel (< 0)
  double n_min_rpm = 500.0;   // speed range of the curves and of the plant (airpath-mvem.md: 500-2000)
  double n_max_rpm = 2000.0;
  double n_idle_rpm = 600.0;  // warm idle (the WHTC's n_idle and the FTP's f_nidle)
};

// The engine's steady-state torque <-> fuel relation at the baseline actuator positions.
struct FuelMap {
  // Fuel [mg/stroke] that makes the brake torque M_e_Nm at N_e_rpm; 0 at or below the motoring torque.
  std::function<double(double N_e_rpm, double M_e_Nm)> fuel_for_torque_mg;
  // Brake torque [N.m] at a fuel; used for the reference torque of fuel-defined scenarios (step/ramp).
  std::function<double(double N_e_rpm, double w_inj_mg)> torque_Nm;
};

// Throws std::invalid_argument naming the problem (missing curve, empty or inverted range, idle
// outside the range).
void validate(const EngineCurves& engine);
void validate(const FuelMap& map);

}  // namespace dieselmpc::cycles
