// Hand-made per-run KPIs for the study's table and target tests.
#pragma once

#include <optional>

#include "dieselmpc/paper/tables.hpp"

namespace dieselmpc::study::testing {

inline kpi::EmissionsKpi emis(double cum, double peak_nox, double avg_soot, double peak_soot, double viol = 0) {
  kpi::EmissionsKpi k;
  k.cumulative_NOx_ppm_s = cum;
  k.peak_NOx_ppm = peak_nox;
  k.average_soot_pct = avg_soot;
  k.peak_soot_pct = peak_soot;
  k.soot_violation_s = viol;
  k.duration_s = 100;
  return k;
}

inline RunResult run(Scenario s, Tuning t, kpi::EmissionsKpi e, std::optional<kpi::EmissionsKpi> physics = std::nullopt) {
  return {s, t, e, physics, std::nullopt, std::nullopt, std::nullopt, std::nullopt};
}

}  // namespace dieselmpc::study::testing
