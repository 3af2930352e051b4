#include "dieselmpc/dyno/envelope.hpp"

#include <algorithm>
#include <array>
#include <cstdio>
#include <cmath>
#include <memory>
#include <stdexcept>

#include "dieselmpc/cycles/from_calibration.hpp"
#include "dieselmpc/cycles/shipped_scenario.hpp"
#include "dieselmpc/calibration/tables.hpp"

namespace dieselmpc::dyno {

double Envelope::fuel_at(double N_e_rpm, double r) const {
  r = std::clamp(r, -1.0, 1.0);
  const double lo = fuel_min_mg(N_e_rpm);
  if (r < 0) return lo + (-r) * (w_inj_overrun_mg - lo);
  return lo + r * (fuel_max_mg(N_e_rpm) - lo);
}
double Envelope::idle_load_fraction(double N) const {
  const double w_idle = fuel_idle_mg(N), lo = fuel_min_mg(N);
  return std::clamp(-(lo - w_idle) / (lo - w_inj_overrun_mg), -1.0, 0.0);
}
double Envelope::clamp_egr(double u) const { return std::clamp(u, u_egr_min_pct, u_egr_max_pct); }
double Envelope::clamp_vgt(double u) const { return std::clamp(u, u_vgt_min_pct, u_vgt_max_pct); }

namespace {
double interp(const std::array<double, 8>& x, const std::array<double, 8>& y, double v) {
  if (v <= x.front()) return y.front();
  if (v >= x.back()) return y.back();
  std::size_t i = 1;
  while (x[i] < v) ++i;
  const double f = (v - x[i - 1]) / (x[i] - x[i - 1]);
  return y[i - 1] + f * (y[i] - y[i - 1]);
}
}  // namespace

Envelope provisional_envelope() {
  Envelope e;
  e.source = "provisional envelope of docs/dyno.md (no calibration tables)";
  static constexpr std::array<double, 8> speed{600, 800, 1000, 1200, 1400, 1600, 1800, 2000};
  static constexpr std::array<double, 8> fuel{150, 200, 240, 250, 240, 220, 200, 180};
  e.fuel_max_mg = [](double n) { return interp(speed, fuel, n); };
  const double n0 = e.N_e_min_rpm, n1 = e.N_e_max_rpm;
  auto fuel_min = [=](double n) { return 12.0 + 38.0 * std::clamp((n - n0) / (n1 - n0), 0.0, 1.0); };
  e.fuel_min_mg = fuel_min;
  // Zero torque lies about 5 % of the fuelled range below fuel_min (5 % of the full-load torque).
  e.fuel_idle_mg = [=](double n) { return fuel_min(n) - 0.05 / 0.95 * (interp(speed, fuel, n) - fuel_min(n)); };
  auto load = [=](double n, double w) {
    return std::clamp((w - fuel_min(n)) / (interp(speed, fuel, n) - fuel_min(n)), 0.0, 1.0);
  };
  e.u_egr_base_pct = [=](double n, double w) { return 50.0 - 35.0 * load(n, w); };
  e.u_vgt_base_pct = [=](double n, double w) {
    const double s = std::clamp((n - n0) / (n1 - n0), 0.0, 1.0);
    return 45.0 + 20.0 * s - 8.0 * load(n, w);
  };
  return e;
}

Envelope calibration_envelope(const std::filesystem::path& dir) {
  auto full = std::make_shared<const calibrate::FullLoadCurve>(calibrate::FullLoadCurve::load(dir / calibrate::kFullLoadFile));
  auto base = std::make_shared<const calibrate::BaselineCalibration>(
      calibrate::BaselineCalibration::load(dir / calibrate::kBaselineFile));
  Envelope e;
  // Paths as seen from the working directory, so a file made in the repository names repository paths.
  const std::filesystem::path shown = std::filesystem::proximate(dir).lexically_normal();
  e.source = "calibration tables " + (shown / calibrate::kFullLoadFile).string() + ", " +
             (shown / calibrate::kTorqueFuelFile).string() + ", " + (shown / calibrate::kBaselineFile).string() +
             " (made by: " + full->header().command + ", version " + full->header().version + ")";
  // The lowest speed: the shipped cycles denormalised on this calibration at the warm idle, as `dieselmpc
  // paper` runs them (their reference speeds are what the plant's dyno speed follows in closed loop).
  e.N_e_idle_rpm = cycles::kDefaultIdle_rpm;
  e.N_e_cycles_min_rpm = e.N_e_idle_rpm;
  for (auto which : {cycles::ShippedScenario::Whtc, cycles::ShippedScenario::Ftp}) {
    cycles::ShippedScenarioOptions so;
    so.calibration_dir = dir;
    so.idle_rpm = e.N_e_idle_rpm;
    const cycles::Scenario sc = cycles::make_shipped_scenario(which, so);
    for (double n : sc.N_e_rpm) e.N_e_cycles_min_rpm = std::min(e.N_e_cycles_min_rpm, n);
  }
  const double lowest = std::floor(e.N_e_cycles_min_rpm / kLowSpeedMargin_rpm) * kLowSpeedMargin_rpm - kLowSpeedMargin_rpm;
  e.N_e_min_rpm = std::max(lowest, std::max(full->N_e_min_rpm(), base->N_e_axis_rpm().front()));
  e.N_e_max_rpm = std::min(2000.0, std::min(full->N_e_max_rpm(), base->N_e_axis_rpm().back()));
  char speeds[160];
  std::snprintf(speeds, sizeof speeds, "; speeds %.0f-%.0f rpm (the WHTC's and FTP's lowest reference speed %.1f rpm "
                "at idle %.0f rpm, rounded down, less %.0f rpm)", e.N_e_min_rpm, e.N_e_max_rpm, e.N_e_cycles_min_rpm,
                e.N_e_idle_rpm, kLowSpeedMargin_rpm);
  e.source += speeds;
  e.fuel_max_mg = [full](double n) { return full->fuel_max_mg(n); };
  // Lowest fuelled load: the fuel of a small positive brake torque (5 % of the full-load torque) on the
  // calibrated torque map, so no steady-state site is motored.
  auto tq = std::make_shared<const calibrate::TorqueFuelMap>(calibrate::TorqueFuelMap::load(dir / calibrate::kTorqueFuelFile));
  e.fuel_min_mg = [full, tq](double n) { return tq->fuel_for_torque_mg(n, 0.05 * full->M_max_Nm(n)); };
  e.fuel_idle_mg = [tq](double n) { return tq->fuel_for_torque_mg(n, 0.0); };
  e.u_egr_base_pct = [base](double n, double w) { return base->u_egr_pct(n, w); };
  e.u_vgt_base_pct = [base](double n, double w) { return base->u_vgt_pct(n, w); };
  return e;
}

}  // namespace dieselmpc::dyno
