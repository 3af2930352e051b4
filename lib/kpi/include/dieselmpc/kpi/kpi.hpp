// Key performance indicators of a run (docs/cycles.md, "KPIs"): over sampled time series, each
// linear between samples, restricted to a window that skips the warm-up.
//
//   cumulative NOx     integral of NOx over the window, trapezoidal rule          [ppm.s]
//   peak NOx / soot    maximum of the piecewise-linear signal in the window       [ppm] / [%]
//   average soot       time-weighted mean: trapezoidal integral / window length   [%]
//   violation time     time where soot > soot_max (crossings interpolated)        [s]
//   % change           100 (run - baseline) / |baseline|                          [%]
//   tracking error     e = actual - target: RMS over the window (trapezoidal mean of e^2), and the same
//                      restricted to steady state: the times t where the target has stayed within a band
//                      of width `steady_band` (max - min) over [t - steady_min_s, t]. The first
//                      steady_min_s after every target move are thereby transient, not steady state.
// A window edge between two samples is handled by linear interpolation. Repeated times (jumps) are
// allowed; decreasing times, non-finite values, mismatched sizes or an empty window throw
// std::invalid_argument naming the signal, sample and time.
#pragma once

#include <limits>
#include <span>
#include <string>
#include <vector>

namespace dieselmpc::csv {
struct Table;
}

namespace dieselmpc::kpi {

struct Window {
  double t_begin = -std::numeric_limits<double>::infinity();
  double t_end = std::numeric_limits<double>::infinity();
  static Window after_warmup(double warmup_s) { return {warmup_s, std::numeric_limits<double>::infinity()}; }
};

// A signal: times and values, same length, times non-decreasing. `name` labels errors.
struct Signal {
  std::span<const double> t;
  std::span<const double> v;
  std::string name = "signal";
};

double integral(const Signal& s, Window w = {});
double time_average(const Signal& s, Window w = {});
struct Peak {
  double value;
  double t_s;  // first time the peak is reached
};
Peak peak(const Signal& s, Window w = {});
Peak trough(const Signal& s, Window w = {});  // the minimum, likewise
double time_above(const Signal& s, double threshold, Window w = {});
// Length of the window actually covered by the samples.
double covered_duration(const Signal& s, Window w = {});
// 100 (value - baseline) / |baseline|; throws std::invalid_argument when the baseline is 0.
double percent_change(double value, double baseline);

struct EmissionsKpi {
  double cumulative_NOx_ppm_s = 0;
  double peak_NOx_ppm = 0, t_peak_NOx_s = 0;
  double average_soot_pct = 0;
  double peak_soot_pct = 0, t_peak_soot_s = 0;
  double soot_violation_s = 0;  // time with soot > soot_max
  double duration_s = 0;        // window length evaluated
};

struct EmissionsOptions {
  Window window;
  double soot_max_pct = std::numeric_limits<double>::infinity();
};

EmissionsKpi emissions_kpi(std::span<const double> t_s, std::span<const double> NOx_ppm,
                           std::span<const double> soot_pct, const EmissionsOptions& options = {});

// The paper's Tables 2-5 cells: each KPI of `run` as % change against `baseline`.
struct EmissionsChange {
  double cumulative_NOx_pct, peak_NOx_pct, average_soot_pct, peak_soot_pct;
};
EmissionsChange change_against(const EmissionsKpi& run, const EmissionsKpi& baseline);

struct TrackingOptions {
  Window window;
  double steady_band = 0.0;     // target range (max - min) allowed in steady state, in the signal's unit
  double steady_min_s = 5.0;    // how long the target must have stayed in the band
};

struct TrackingKpi {
  double rms = 0;           // RMS of actual - target over the window
  double max_abs = 0;       // largest |actual - target| at a sample in the window
  double steady_rms = 0;    // RMS over steady-state time (0 when there is none)
  double steady_mean = 0;   // mean (signed offset) over steady-state time
  double steady_time_s = 0; // steady-state time found in the window
  double duration_s = 0;
};

TrackingKpi tracking_kpi(std::span<const double> t_s, std::span<const double> target,
                         std::span<const double> actual, const TrackingOptions& options = {});
// The steady-state flag per sample (exposed for plots and tests).
std::vector<bool> steady_state_mask(std::span<const double> t_s, std::span<const double> target, double steady_band,
                                    double steady_min_s);

// What limiting the fuel costs (the ECU's smoke limiter, and the EMPC's own fuel trade):
//   torque_deficit_rms_Nm   RMS over the window of requested minus delivered brake torque, trapezoidal [N.m]
//   smoke_limiter_active_s  time the smoke limiter is active (its 0/1 flag above 0.5, crossings interpolated) [s]
struct DriveKpi {
  double torque_deficit_rms_Nm = 0;
  double smoke_limiter_active_s = 0;
  double duration_s = 0;
};
// `limiter_active` may be empty (a plant without a smoke limiter): smoke_limiter_active_s = 0.
DriveKpi drive_kpi(std::span<const double> t_s, std::span<const double> M_requested_Nm,
                   std::span<const double> M_delivered_Nm, std::span<const double> limiter_active, Window window = {});

// From a results CSV (lib/csv) by column names.
EmissionsKpi emissions_kpi(const csv::Table& results, const std::string& time_column, const std::string& NOx_column,
                           const std::string& soot_column, const EmissionsOptions& options = {});
TrackingKpi tracking_kpi(const csv::Table& results, const std::string& time_column, const std::string& target_column,
                         const std::string& actual_column, const TrackingOptions& options = {});

}  // namespace dieselmpc::kpi
