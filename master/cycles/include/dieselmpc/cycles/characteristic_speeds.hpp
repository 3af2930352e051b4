// Characteristic speeds of an engine from its full-load curve, as the two regulations define them.
//
// WHTC (UN GTR No. 4, denormalization of the reference cycle): with P(n) = M_max(n) * n * 2pi/60 and
// P_max its maximum,
//   n_lo   lowest speed where P = 55 % P_max;   n_hi  highest speed where P = 70 % P_max;
//   n_95h  highest speed where P = 95 % P_max;
//   n_pref speed where the integral of M_max from n_idle reaches 51 % of the integral n_idle..n_95h.
// FTP (40 CFR 1065.610, maximum test speed): normalize speed by the speed at P_max and power by P_max,
//   take the maximum of n_norm^2 + P_norm^2; f_ntest is the mean of the lowest and highest speeds where the
//   sum reaches 98 % of that maximum.
//
// The curve is sampled every `grid_rpm`; each crossing is bracketed on the grid and then bisected on
// the curve itself (to 1e-9 rpm); the torque integral is the trapezoid rule on the grid, and the
// 51 % point is solved exactly in its grid cell with the torque linear across the cell.
#pragma once

#include "dieselmpc/cycles/engine_curves.hpp"

namespace dieselmpc::cycles {

struct PowerPeak {
  double n_Pmax_rpm;  // speed of maximum power (the lowest, if the maximum is a plateau)
  double P_max_kW;
};

struct WhtcSpeeds {
  double n_idle_rpm, n_lo_rpm, n_pref_rpm, n_hi_rpm, n_95h_rpm;
  double P_max_kW, n_Pmax_rpm;
  double area_idle_95h_Nm_rpm;  // integral of M_max from n_idle to n_95h
  // True where the power is still above the level at the end of the range: the speed is then that
  // end (the plant's range cuts the curve; the report must say so).
  bool n_lo_at_range_end, n_hi_at_range_end, n_95h_at_range_end;
  // n_ref = n_norm/100 * (0.45 n_lo + 0.45 n_pref + 0.10 n_hi - n_idle) * 2.0327 + n_idle
  double reference_speed_rpm(double speed_norm_pct) const;
};

struct FtpSpeeds {
  double f_nidle_rpm, f_ntest_rpm;
  double f_nlow98_rpm, f_nhigh98_rpm;  // the two 98 % speeds averaged into f_ntest
  double P_max_kW, n_Pmax_rpm;
  double sum_max, n_sum_max_rpm;  // max of n_norm^2 + P_norm^2 and where it is
  bool low98_at_range_end, high98_at_range_end;
  // f_nref = %speed/100 * (f_ntest - f_nidle) + f_nidle
  double reference_speed_rpm(double speed_norm_pct) const;
};

double power_kW(double M_Nm, double n_rpm);
PowerPeak power_peak(const EngineCurves& engine, double grid_rpm = 0.5);

// A level still exceeded at an end of the range gives that end, flagged *_at_range_end (the same rule
// as calibrate::FullLoadCurve::lowest/highest_speed_at_power_rpm); std::runtime_error when a level is
// never reached at all.
WhtcSpeeds whtc_speeds(const EngineCurves& engine, double grid_rpm = 0.5);
FtpSpeeds ftp_speeds(const EngineCurves& engine, double grid_rpm = 0.5);

// The formulas alone, for characteristic speeds given from elsewhere (the README's worked examples).
double whtc_reference_speed_rpm(double speed_norm_pct, double n_idle, double n_lo, double n_pref, double n_hi);
double ftp_reference_speed_rpm(double speed_norm_pct, double f_ntest, double f_nidle);

}  // namespace dieselmpc::cycles
