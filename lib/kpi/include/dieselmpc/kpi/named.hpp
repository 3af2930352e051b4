// The KPIs of a run by name, for tools that pick KPIs from a list instead of from struct fields (the
// sweep's spec and merged CSV, docs/sweep.md). One name per KPI, with its unit in the name where it has
// one: "cumulative_NOx_ppm_s", "average_soot_pct", "p_im_rms_kPa". A KPI added to EmissionsKpi,
// TrackingKpi or DriveKpi gets its line here, and every sweep sees it.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "dieselmpc/kpi/kpi.hpp"

namespace dieselmpc::kpi {

struct NamedValue {
  std::string name;  // e.g. "peak_NOx_ppm"
  std::string unit;  // e.g. "ppm"
  double value = 0;
};

// cumulative_NOx_ppm_s, peak_NOx_ppm, average_soot_pct, peak_soot_pct, soot_violation_s, each with
// `prefix` in front ("" for the loop's emissions model, "physics_" for the second opinion).
void append_named(const EmissionsKpi& k, std::string_view prefix, std::vector<NamedValue>& out);

// <signal>_rms_<unit>, <signal>_max_abs_<unit>, <signal>_steady_rms_<unit>, <signal>_steady_mean_<unit>:
// the tracking error of one signal ("p_im", "kPa" gives p_im_rms_kPa, ...); unit "%" is written "pct".
void append_named(const TrackingKpi& k, std::string_view signal, std::string_view unit, std::vector<NamedValue>& out);

// torque_deficit_rms_Nm, smoke_limiter_active_s: what limiting the fuel costs (kpi.hpp, DriveKpi).
void append_named(const DriveKpi& k, std::vector<NamedValue>& out);

}  // namespace dieselmpc::kpi
