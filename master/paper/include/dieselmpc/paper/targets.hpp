// Issue 12 item 5's targets for the study, computed from the runs' own KPIs (RunResult: the loop's
// network, EmissionsNN, judged; the physics model's second opinion on the same closed loop beside it):
//
//   SootLimitTimeHalved  EMPC-C, D on FTP and WHTC: time above the soot limit <= 1/2 the baseline's
//   NoPeakPinned         every cycle run: peak soot below the opacimeter's full scale (kSootFullScalePct; the
//                        network, trained on its readings, and the NN's own 100 % output limit sit at or above it)
//   PeakSootLowered      EMPC-C, D on FTP and WHTC: peak soot below the baseline's
//   BNoxCut              EMPC-B on FTP and WHTC: cumulative NOx at least 15 % below the baseline's
//   DLowersNoxAndSoot    EMPC-D on FTP and WHTC: cumulative NOx and average soot below the baseline's (one row each)
//   TipInNnVsPhysics     step/ramp, every run: peak NOx of the network within 15 % of the physics model's
//   NoIdleEgrOscillation every cycle run: the EGR command in sustained oscillation below 5 % of the idle time
//                        (kpi::idle_oscillation, the vendor-plant acceptance check's definition and limit)
//
// Each check compares exactly at its threshold (on the same scale: a cut of exactly 15 %, a time of exactly half,
// a tip-in exactly 15 % apart is met; "lower" is strict). A check whose run, baseline or physics opinion is missing
// is "no run", neither met nor not met: every tuning of kTunings has its row on each cycle and the step/ramp, so
// a tuning whose run is missing (failed, or not run) never lets a target read plain "met".
#pragma once

#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/paper/tables.hpp"

namespace dieselmpc::study {

// The opacimeter's full scale (dyno::MeasurementChain::opacity_max_pct, master/dyno/sensors.hpp): the training data
// never reads above it, so a network peak there is pinned at the instrument, not measured.
inline constexpr double kSootFullScalePct = 99.9;
inline constexpr double kBNoxCutPct = 15.0;             // EMPC-B's cumulative NOx cut, at least
inline constexpr double kTipInNnVsPhysicsPct = 15.0;    // |NN - physics| / physics peak NOx on the tip-in, at most
inline constexpr double kSootLimitTimeRatio = 0.5;      // EMPC-C/D's time above the limit, at most, of the baseline's

enum class Target {
  SootLimitTimeHalved,
  NoPeakPinned,
  PeakSootLowered,
  BNoxCut,
  DLowersNoxAndSoot,
  TipInNnVsPhysics,
  NoIdleEgrOscillation
};
inline constexpr Target kTargets[] = {Target::SootLimitTimeHalved, Target::NoPeakPinned,      Target::PeakSootLowered,
                                      Target::BNoxCut,             Target::DLowersNoxAndSoot, Target::TipInNnVsPhysics,
                                      Target::NoIdleEgrOscillation};
std::string_view description(Target t);  // the target as the issue states it
std::string_view label(Target t);        // a short name for the table's rows: "soot-limit time halved", ...

enum class Verdict { Met, NotMet, NoRun };
std::string_view name(Verdict v);  // "yes", "no", "no run"

struct TargetCheck {
  Target target;
  Scenario scenario;
  Tuning tuning;
  std::string_view quantity;  // the KPI compared: "time above the soot limit", "peak soot", "cumulative NOx",
                              // "average soot", "peak NOx"
  double value;         // the NN's figure: % change against the baseline; the peak [%] for NoPeakPinned; the
                        // oscillating share of the idle time [%] for NoIdleEgrOscillation; NN vs
                        // physics [%] for the tip-in. NaN: no run (or a zero baseline, no % change)
  double physics_value; // the physics model's figure of the same (the physics peak NOx [ppm] for the tip-in); NaN: none
  double threshold;     // on the value's scale, with `relation`
  std::string_view relation;  // "<=", "<", ">=" ... how value must stand to threshold
  std::string figure;   // the NN's figure as printed (with the absolute values it comes from)
  std::string physics_figure;
  Verdict verdict;
};

// Every check, in kTargets order, then scenario and tuning order. Throws StudyError (via the runs' index) when a
// (scenario, tuning) appears twice.
std::vector<TargetCheck> item5_targets(std::span<const RunResult> runs);

struct TargetSummary {
  Target target;
  int met = 0, not_met = 0, no_run = 0;
};
std::vector<TargetSummary> summarize(std::span<const TargetCheck> checks);  // one per Target, kTargets order

// "**Issue 12 item 5 targets**" with the per-check table and the per-target summary.
std::string targets_markdown(std::span<const TargetCheck> checks);
csv::Table targets_csv(std::span<const TargetCheck> checks);

}  // namespace dieselmpc::study
