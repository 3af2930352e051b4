// The engine's operating envelope and baseline actuator calibration as the dyno needs them: where the
// steady-state sites and the transient program may go (speed range, full-load fuel per speed) and the
// baseline EGR/VGT positions around which the actuators are moved. Two sources:
//   - the tables of `dieselmpc calibrate` (resources/calibration/, library dmpc_calibration), the default;
//   - a provisional envelope written down in docs/dyno.md, for a build without those tables.
#pragma once

#include <filesystem>
#include <functional>
#include <string>

namespace dieselmpc::dyno {

struct Envelope {
  std::string source;          // one line for the file headers: where the numbers come from
  // Speed range used by both datasets. From the calibration: down to the lowest speed the shipped cycles
  // ask of this engine (the FTP's negative normalised speeds run below the warm idle) less a margin, so the
  // closed loop's idle lies inside the data, not on its edge.
  double N_e_min_rpm = 600;
  double N_e_max_rpm = 2000;
  double N_e_idle_rpm = 600;   // the cycles' warm idle (n_idle = f_nidle of docs/cycles.md)
  double N_e_cycles_min_rpm = 600;  // the lowest reference speed of the shipped cycles (WHTC, FTP) on this engine
  double w_inj_overrun_mg = 1; // fuel in tip-outs to overrun (the plant's minimum)
  double u_egr_min_pct = 0, u_egr_max_pct = 100;  // EGR valve travel: all of it (the flow is flat above ~80 %, but the
                                                   // controllers use it and the network sees the position)
  double u_vgt_min_pct = 20, u_vgt_max_pct = 100; // VGT travel (100 = open)
  std::function<double(double)> fuel_min_mg;  // lowest fuelled load at a speed (load fraction 0)
  std::function<double(double)> fuel_max_mg;  // full-load fuel at a speed (load fraction 1)
  std::function<double(double)> fuel_idle_mg; // fuel of zero brake torque at a speed (idle / no load)
  std::function<double(double, double)> u_egr_base_pct, u_vgt_base_pct;  // baseline at (N_e, w_inj)

  // w_inj at load fraction r in [-1, 1] (clamped): r in [0, 1] spans the fuelled range [fuel_min, fuel_max]
  // at N_e; r in [-1, 0) is the overrun band below it, down to w_inj_overrun_mg (motoring) at r = -1.
  double fuel_at(double N_e_rpm, double load_fraction) const;
  // The load fraction of idle (zero brake torque, fuel_idle_mg) at N_e: in the overrun band, where fuel_at is linear.
  double idle_load_fraction(double N_e_rpm) const;
  double clamp_egr(double u) const;
  double clamp_vgt(double u) const;
};

// Documented in docs/dyno.md ("Provisional envelope"): a full-load fuel curve read off the plant's steady
// states (lambda_O about 1.3-1.6, p_em below ~400 kPa) and baseline positions shaped like a Euro VI
// calibration (EGR closing with load, VGT opening with speed).
Envelope provisional_envelope();

// The margin below the cycles' lowest speed (and the rounding: down to a multiple of it).
inline constexpr double kLowSpeedMargin_rpm = 10;

// From calibration tables in `dir` (full_load_curve.csv, baseline_calibration.csv). Throws
// std::runtime_error naming the file when they cannot be read.
Envelope calibration_envelope(const std::filesystem::path& dir);

}  // namespace dieselmpc::dyno
