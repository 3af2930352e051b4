#include "dieselmpc/paper/targets.hpp"

#include "table_format.hpp"

#include <cmath>
#include <limits>

#include "dieselmpc/text/number.hpp"

namespace dieselmpc::study {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

using detail::fmt_change;
using detail::fmt_value;

// % change, NaN for a zero baseline (no % change; the verdicts below never divide).
double change_or_nan(double value, double baseline) {
  return baseline == 0 ? kNaN : kpi::percent_change(value, baseline);
}

std::string fmt_pct(double change_pct) { return std::isfinite(change_pct) ? fmt_change(change_pct) : "no % (zero baseline)"; }

Verdict verdict(bool met) { return met ? Verdict::Met : Verdict::NotMet; }

class Checker {
public:
  explicit Checker(std::span<const RunResult> runs) : by_(detail::index_runs(runs)) {}

  const RunResult* find(Scenario s, Tuning t) const {
    auto it = by_.find({s, t});
    return it == by_.end() ? nullptr : it->second;
  }

  TargetCheck no_run(Target target, Scenario s, Tuning t, std::string_view quantity, double threshold,
                     std::string_view relation, std::string why) const {
    return {target, s, t, quantity, kNaN, kNaN, threshold, relation, std::move(why), "-", Verdict::NoRun};
  }

  // A KPI of (s, t) against the same scenario's baseline: the NN's figure judged by `met(value, baseline)`,
  // compared on the KPIs themselves so that a run exactly at the threshold is met however the % rounds.
  template <class Get, class Met>
  TargetCheck against_baseline(Target target, Scenario s, Tuning t, std::string_view quantity, std::string_view unit,
                               double threshold_pct, std::string_view relation, Get get, Met met) const {
    const RunResult* run = find(s, t);
    const RunResult* base = find(s, Tuning::Baseline);
    if (!run || !base)
      return no_run(target, s, t, quantity, threshold_pct, relation,
                    !run ? "no run" : "no baseline (w/o EMPC) run");
    const double v = get(run->emissions), b = get(base->emissions);
    TargetCheck c{target, s, t, quantity, change_or_nan(v, b), kNaN, threshold_pct, relation, {}, "-", verdict(met(v, b))};
    c.figure = fmt_value(v) + " " + std::string(unit) + " against " + fmt_value(b) + ": " + fmt_pct(c.value);
    if (run->physics && base->physics) {
      const double pv = get(*run->physics), pb = get(*base->physics);
      c.physics_value = change_or_nan(pv, pb);
      c.physics_figure = fmt_value(pv) + " " + std::string(unit) + " against " + fmt_value(pb) + ": " +
                         fmt_pct(c.physics_value) + " (" + (met(pv, pb) ? "would be met" : "would not be met") + ")";
    }
    return c;
  }

private:
  std::map<std::pair<Scenario, Tuning>, const RunResult*> by_;
};

constexpr Scenario kCycles[] = {Scenario::Ftp, Scenario::Whtc};

double violation(const kpi::EmissionsKpi& k) { return k.soot_violation_s; }
// One of the tables' four KPIs (metric_value), as a getter.
auto metric(Metric m) {
  return [m](const kpi::EmissionsKpi& k) { return metric_value(k, m); };
}

bool strictly_lower(double v, double b) { return v < b; }

// The threshold as the table prints it (no '|': it sits in a Markdown cell).
std::string threshold_text(const TargetCheck& c) {
  switch (c.target) {
    case Target::SootLimitTimeHalved: return "<= " + text::fixed(kSootLimitTimeRatio, 1) + " x the baseline's";
    case Target::NoPeakPinned: return "< " + text::fixed(c.threshold, 1) + " %";
    case Target::PeakSootLowered:
    case Target::DLowersNoxAndSoot: return "< the baseline's";
    case Target::BNoxCut: return "<= \xE2\x88\x92" + text::fixed(kBNoxCutPct, 0) + " %";
    case Target::TipInNnVsPhysics: return "within \xC2\xB1" + text::fixed(c.threshold, 0) + " %";
    case Target::NoIdleEgrOscillation: return "< " + text::fixed(c.threshold, 0) + " % of the idle time";
  }
  return "?";
}

}  // namespace

std::string_view label(Target t) {
  switch (t) {
    case Target::SootLimitTimeHalved: return "soot-limit time halved";
    case Target::NoPeakPinned: return "no peak pinned";
    case Target::PeakSootLowered: return "peak soot lowered";
    case Target::BNoxCut: return "EMPC-B NOx cut";
    case Target::DLowersNoxAndSoot: return "EMPC-D lowers NOx, soot";
    case Target::TipInNnVsPhysics: return "tip-in NN vs physics";
    case Target::NoIdleEgrOscillation: return "no idle EGR oscillation";
  }
  throw StudyError("study: unknown target");
}

std::string_view description(Target t) {
  switch (t) {
    case Target::SootLimitTimeHalved: return "EMPC-C and D: time above the soot limit at most half the baseline's, FTP and WHTC";
    case Target::NoPeakPinned: return "no cycle peak pinned at an instrument or output limit (peak soot below the opacimeter's 99.9 % full scale)";
    case Target::PeakSootLowered: return "EMPC-C and D lower peak soot, FTP and WHTC";
    case Target::BNoxCut: return "EMPC-B cumulative NOx at least 15 % below the baseline, FTP and WHTC";
    case Target::DLowersNoxAndSoot: return "EMPC-D lowers cumulative NOx and average soot, FTP and WHTC";
    case Target::TipInNnVsPhysics: return "step/ramp tip-in peak NOx, network vs physics model within 15 %, every run";
    case Target::NoIdleEgrOscillation:
      return "no sustained EGR oscillation at idle (below 5 % of the idle time, the vendor-plant check), every cycle run";
  }
  throw StudyError("study: unknown target");
}

std::string_view name(Verdict v) {
  switch (v) {
    case Verdict::Met: return "yes";
    case Verdict::NotMet: return "no";
    case Verdict::NoRun: return "no run";
  }
  return "?";
}

std::vector<TargetCheck> item5_targets(std::span<const RunResult> runs) {
  const Checker ck(runs);
  std::vector<TargetCheck> out;

  for (Scenario s : kCycles)
    for (Tuning t : {Tuning::C, Tuning::D})
      out.push_back(ck.against_baseline(Target::SootLimitTimeHalved, s, t, "time above the soot limit", "s",
                                        -100.0 * (1.0 - kSootLimitTimeRatio), "<=", violation,
                                        [](double v, double b) { return v <= kSootLimitTimeRatio * b; }));

  for (Scenario s : kCycles)
    for (Tuning t : kTunings) {
      const RunResult* r = ck.find(s, t);
      if (!r) {  // asked for but missing or failed: not judged, never counted as met
        out.push_back(ck.no_run(Target::NoPeakPinned, s, t, "peak soot", kSootFullScalePct, "<", "no run"));
        continue;
      }
      const double peak = r->emissions.peak_soot_pct;
      TargetCheck c{Target::NoPeakPinned, s, t, "peak soot", peak, kNaN, kSootFullScalePct, "<",
                    fmt_value(peak) + " %", "-", verdict(peak < kSootFullScalePct)};
      if (r->physics) {
        c.physics_value = r->physics->peak_soot_pct;
        c.physics_figure = fmt_value(c.physics_value) + " %";
      }
      out.push_back(c);
    }

  for (Scenario s : kCycles)
    for (Tuning t : {Tuning::C, Tuning::D})
      out.push_back(ck.against_baseline(Target::PeakSootLowered, s, t, "peak soot", "%", 0.0, "<", metric(Metric::PeakSoot),
                                        strictly_lower));

  for (Scenario s : kCycles)
    out.push_back(ck.against_baseline(Target::BNoxCut, s, Tuning::B, "cumulative NOx", "ppm.s", -kBNoxCutPct, "<=",
                                      metric(Metric::CumulativeNOx), [](double v, double b) {
                                        // v <= (1 - 15 %) b, on the scale of the percentages: exact at the threshold
                                        return 100.0 * (b - v) >= kBNoxCutPct * std::abs(b);
                                      }));

  for (Scenario s : kCycles) {
    out.push_back(ck.against_baseline(Target::DLowersNoxAndSoot, s, Tuning::D, "cumulative NOx", "ppm.s", 0.0, "<",
                                      metric(Metric::CumulativeNOx), strictly_lower));
    out.push_back(ck.against_baseline(Target::DLowersNoxAndSoot, s, Tuning::D, "average soot", "%", 0.0, "<",
                                      metric(Metric::AverageSoot), strictly_lower));
  }

  for (Tuning t : kTunings) {
    const RunResult* r = ck.find(Scenario::StepRamp, t);
    constexpr std::string_view q = "peak NOx";
    if (!r) {
      out.push_back(ck.no_run(Target::TipInNnVsPhysics, Scenario::StepRamp, t, q, kTipInNnVsPhysicsPct, "<=", "no run"));
      continue;
    }
    if (!r->physics || r->physics->peak_NOx_ppm <= 0) {
      out.push_back(ck.no_run(Target::TipInNnVsPhysics, Scenario::StepRamp, t, q, kTipInNnVsPhysicsPct, "<=",
                              !r->physics ? "no physics model in the run" : "physics peak NOx is 0"));
      continue;
    }
    const double nn = r->emissions.peak_NOx_ppm, ph = r->physics->peak_NOx_ppm;
    const double diff_pct = kpi::percent_change(nn, ph);
    TargetCheck c{Target::TipInNnVsPhysics, Scenario::StepRamp, t, q, diff_pct, ph, kTipInNnVsPhysicsPct, "|.| <=",
                  fmt_value(nn) + " ppm against the physics model's " + fmt_value(ph) + ": " +
                      (diff_pct >= 0 ? "+" : "\xE2\x88\x92") + text::fixed(std::abs(diff_pct), 1) + " %",
                  fmt_value(ph) + " ppm",
                  verdict(100.0 * std::abs(nn - ph) <= kTipInNnVsPhysicsPct * ph)};
    out.push_back(c);
  }

  // The EGR command at idle: the network plays no part (a controller and airpath figure), so no physics column.
  for (Scenario s : kCycles)
    for (Tuning t : kTunings) {
      const RunResult* r = ck.find(s, t);
      constexpr std::string_view q = "EGR command oscillating at idle";
      const double limit = kpi::kIdleOscillationLimitPct;
      if (!r) {  // as for the peaks: missing or failed is not judged
        out.push_back(ck.no_run(Target::NoIdleEgrOscillation, s, t, q, limit, "<", "no run"));
        continue;
      }
      if (!r->idle_egr || r->idle_egr->idle_s <= 0) {
        out.push_back(ck.no_run(Target::NoIdleEgrOscillation, s, t, q, limit, "<",
                                !r->idle_egr ? "no EGR command or speed recorded" : "no idle phase in the run"));
        continue;
      }
      const double pct = r->idle_egr->oscillating_pct;
      out.push_back({Target::NoIdleEgrOscillation, s, t, q, pct, kNaN, limit, "<",
                     text::fixed(pct, 2) + " % of " + fmt_value(r->idle_egr->idle_s) + " s of idle", "-",
                     verdict(pct < limit)});
    }
  return out;
}

std::vector<TargetSummary> summarize(std::span<const TargetCheck> checks) {
  std::vector<TargetSummary> out;
  for (Target t : kTargets) {
    TargetSummary s{t};
    for (const TargetCheck& c : checks) {
      if (c.target != t) continue;
      (c.verdict == Verdict::Met ? s.met : c.verdict == Verdict::NotMet ? s.not_met : s.no_run)++;
    }
    out.push_back(s);
  }
  return out;
}

std::string targets_markdown(std::span<const TargetCheck> checks) {
  std::string md =
      "**Issue 12 item 5 targets** (computed from the runs' KPIs: judged on the loop's network, the physics model's "
      "figure on the same closed loop beside it; thresholds compared on the KPIs, so a run exactly at one meets it; "
      "every check below)\n\n";
  // One row per target: each check's figure, "FTP EMPC-C ↓ 55.963%; ...".
  auto short_figure = [](const TargetCheck& c, bool physics) -> std::string {
    const double v = physics ? c.physics_value : c.value;
    if (c.verdict == Verdict::NoRun) return physics ? "-" : c.figure;  // why it is not judged
    if (c.target == Target::TipInNnVsPhysics)
      return physics ? fmt_value(v) + " ppm"
                     : (v >= 0 ? "+" : "\xE2\x88\x92") + text::fixed(std::abs(v), 1) + " %";
    if (!std::isfinite(v)) return physics ? "-" : "no %";
    if (c.target == Target::NoIdleEgrOscillation) return text::fixed(v, 2) + " %";
    return c.target == Target::NoPeakPinned ? fmt_value(v) + " %" : fmt_pct(v);
  };
  std::vector<std::vector<std::string>> summary_rows;
  for (const TargetSummary& s : summarize(checks)) {
    std::string nn, ph, threshold = "-";
    for (const TargetCheck& c : checks) {
      if (c.target != s.target) continue;
      const std::string run = std::string(name(c.scenario)) + " " + std::string(name(c.tuning)) +
                              (s.target == Target::DLowersNoxAndSoot ? " " + std::string(c.quantity) : "");
      nn += (nn.empty() ? "" : "; ") + run + " " + short_figure(c, false);
      ph += (ph.empty() ? "" : "; ") + run + " " + short_figure(c, true);
      threshold = threshold_text(c);
    }
    const int judged = s.met + s.not_met;
    std::string verdict = judged == 0                     ? std::string("not judged (no run or no data)")
                          : s.not_met == 0 && s.no_run == 0 ? std::string("**met**")
                                                            : std::string(s.not_met == 0 ? "**met where judged**" : "**not met**") +
                                                                  " (" + std::to_string(s.met) + " of " + std::to_string(judged) + ")";
    if (s.no_run && judged) verdict += ", " + std::to_string(s.no_run) + " not judged (no run or no data)";
    summary_rows.push_back({std::string(description(s.target)), nn.empty() ? "-" : nn, ph.empty() ? "-" : ph, threshold, verdict});
  }
  md += detail::md_table({"target", "network (judged)", "physics model", "threshold", "met"}, summary_rows) + "\n";
  std::vector<std::vector<std::string>> rows;
  for (const TargetCheck& c : checks)
    rows.push_back({std::string(label(c.target)), std::string(name(c.scenario)) + " " + std::string(name(c.tuning)),
                    std::string(c.quantity), c.figure, c.physics_figure, threshold_text(c), std::string(name(c.verdict))});
  md += detail::md_table({"target", "run", "KPI", "network (judged)", "physics model", "threshold", "met"}, rows);
  return md;
}

csv::Table targets_csv(std::span<const TargetCheck> checks) {
  csv::Table out;
  out.source = "targets";
  std::vector<double> target, scenario, tuning, value, physics, threshold, met;
  for (const TargetCheck& c : checks) {
    target.push_back(static_cast<int>(c.target));
    scenario.push_back(code(c.scenario));
    tuning.push_back(code(c.tuning));
    value.push_back(c.value);
    physics.push_back(c.physics_value);
    threshold.push_back(c.threshold);
    met.push_back(c.verdict == Verdict::Met ? 1.0 : c.verdict == Verdict::NotMet ? 0.0 : kNaN);
  }
  out.add_column("target", "code", target);
  out.add_column("scenario", "code", scenario);
  out.add_column("tuning", "code", tuning);
  out.add_column("value", "%", value);
  out.add_column("physics_value", "%", physics);
  out.add_column("threshold", "%", threshold);
  out.add_column("met", "1/0", met);
  return out;
}

}  // namespace dieselmpc::study
