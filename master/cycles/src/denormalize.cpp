#include "dieselmpc/cycles/denormalize.hpp"

#include <algorithm>
#include <cstdio>
#include <stdexcept>

namespace dieselmpc::cycles {

namespace {

std::string f1(const char* fmt, double v) {
  char b[128];
  std::snprintf(b, sizeof b, fmt, v);
  return b;
}

}  // namespace

ReferenceCycle denormalize(const CycleTable& cycle, const EngineCurves& engine, const DenormalizeOptions& options) {
  validate(engine);
  ReferenceCycle r;
  r.name = cycle.name;
  r.kind = cycle.kind;
  r.whtc_motoring = options.whtc_motoring;
  r.n_min_rpm = engine.n_min_rpm;
  r.n_max_rpm = engine.n_max_rpm;

  bool forty_pct = false;
  switch (cycle.kind) {
    case CycleKind::Whtc:
      r.whtc = whtc_speeds(engine, options.grid_rpm);
      forty_pct = options.whtc_motoring == WhtcMotoring::FortyPercentFullLoad;
      break;
    case CycleKind::Ftp:
      r.ftp = ftp_speeds(engine, options.grid_rpm);
      break;
    case CycleKind::Other:
      throw std::invalid_argument("denormalize: cycle '" + cycle.name + "' (" + cycle.source +
                                  ") is neither WHTC nor FTP: no regulation to denormalize it by");
  }

  const std::size_t n = cycle.size();
  r.time_s = cycle.time_s;
  r.N_e_rpm.resize(n);
  r.N_e_formula_rpm.resize(n);
  r.M_ref_Nm.resize(n);
  r.motoring = cycle.motoring;
  r.clamped.assign(n, 0);
  for (std::size_t i = 0; i < n; ++i) {
    const double speed = r.whtc ? r.whtc->reference_speed_rpm(cycle.speed_pct[i]) : r.ftp->reference_speed_rpm(cycle.speed_pct[i]);
    r.N_e_formula_rpm[i] = speed;
    double N = speed;
    if (N < engine.n_min_rpm) {
      N = engine.n_min_rpm;
      r.clamped[i] = 1;
      ++r.clamped_low;
    } else if (N > engine.n_max_rpm) {
      N = engine.n_max_rpm;
      r.clamped[i] = 1;
      ++r.clamped_high;
    }
    r.N_e_rpm[i] = N;
    if (cycle.motoring[i]) {
      r.M_ref_Nm[i] = forty_pct ? -0.40 * engine.M_max_Nm(N) : engine.M_motoring_Nm(N);
    } else {
      r.M_ref_Nm[i] = cycle.torque_pct[i] / 100.0 * engine.M_max_Nm(N);
    }
  }
  return r;
}

std::vector<std::string> ReferenceCycle::describe() const {
  std::vector<std::string> out;
  if (whtc) {
    const auto& w = *whtc;
    out.push_back("WHTC denormalized per UN GTR No. 4: n_idle " + f1("%.1f", w.n_idle_rpm) + " rpm, n_lo " +
                  f1("%.1f", w.n_lo_rpm) + ", n_pref " + f1("%.1f", w.n_pref_rpm) + ", n_hi " + f1("%.1f", w.n_hi_rpm) +
                  ", n_95h " + f1("%.1f", w.n_95h_rpm) + " rpm (P_max " + f1("%.1f", w.P_max_kW) + " kW at " +
                  f1("%.1f", w.n_Pmax_rpm) + " rpm); 100 % speed = " + f1("%.1f", w.reference_speed_rpm(100)) + " rpm");
    if (w.n_lo_at_range_end) out.push_back("n_lo is the lower end of the speed range (power above 55 % there)");
    if (w.n_hi_at_range_end) out.push_back("n_hi is the upper end of the speed range (power above 70 % there)");
    if (w.n_95h_at_range_end) out.push_back("n_95h is the upper end of the speed range (power above 95 % there)");
    out.push_back(std::string("motoring records: ") +
                  (whtc_motoring == WhtcMotoring::FortyPercentFullLoad ? "-40 % of the full-load torque"
                                                                       : "the engine's closed-throttle torque") +
                  ", zero fuel");
  }
  if (ftp) {
    const auto& f = *ftp;
    out.push_back("FTP denormalized per 40 CFR 86.1333 / 1065.610: f_nidle " + f1("%.1f", f.f_nidle_rpm) +
                  " rpm, f_ntest " + f1("%.1f", f.f_ntest_rpm) + " rpm (98 % speeds " + f1("%.1f", f.f_nlow98_rpm) +
                  " and " + f1("%.1f", f.f_nhigh98_rpm) + " rpm; P_max " + f1("%.1f", f.P_max_kW) + " kW at " +
                  f1("%.1f", f.n_Pmax_rpm) + " rpm)");
    if (f.high98_at_range_end) out.push_back("the upper 98 % speed is the upper end of the speed range");
    if (f.low98_at_range_end) out.push_back("the lower 98 % speed is the lower end of the speed range");
    out.push_back("motoring records: the engine's closed-throttle torque, zero fuel");
  }
  out.push_back("speeds clamped to [" + f1("%.0f", n_min_rpm) + ", " + f1("%.0f", n_max_rpm) + "] rpm: " +
                std::to_string(clamped_count()) + " of " + std::to_string(size()) + " records (" +
                std::to_string(clamped_low) + " below, " + std::to_string(clamped_high) + " above)");
  return out;
}

}  // namespace dieselmpc::cycles
