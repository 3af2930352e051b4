#include "dieselmpc/kpi/named.hpp"

namespace dieselmpc::kpi {

void append_named(const EmissionsKpi& k, std::string_view prefix, std::vector<NamedValue>& out) {
  const std::string p(prefix);
  out.push_back({p + "cumulative_NOx_ppm_s", "ppm.s", k.cumulative_NOx_ppm_s});
  out.push_back({p + "peak_NOx_ppm", "ppm", k.peak_NOx_ppm});
  out.push_back({p + "average_soot_pct", "%", k.average_soot_pct});
  out.push_back({p + "peak_soot_pct", "%", k.peak_soot_pct});
  out.push_back({p + "soot_violation_s", "s", k.soot_violation_s});
}

void append_named(const TrackingKpi& k, std::string_view signal, std::string_view unit, std::vector<NamedValue>& out) {
  const std::string u(unit);
  const std::string suffix = "_" + (u == "%" ? std::string("pct") : u);
  const std::string s(signal);
  out.push_back({s + "_rms" + suffix, u, k.rms});
  out.push_back({s + "_max_abs" + suffix, u, k.max_abs});
  out.push_back({s + "_steady_rms" + suffix, u, k.steady_rms});
  out.push_back({s + "_steady_mean" + suffix, u, k.steady_mean});
}

void append_named(const DriveKpi& k, std::vector<NamedValue>& out) {
  out.push_back({"torque_deficit_rms_Nm", "N.m", k.torque_deficit_rms_Nm});
  out.push_back({"smoke_limiter_active_s", "s", k.smoke_limiter_active_s});
}

}  // namespace dieselmpc::kpi
