// Issue 12 item 5's targets (master/paper targets.hpp) on hand-made KPIs whose verdicts are known: every target
// met with its limit exactly at the threshold, each one missed by the smallest step past it, missing runs and
// physics opinions, and the Markdown / CSV the study writes.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>
#include <unistd.h>

#include "dieselmpc/paper/targets.hpp"
#include "study_kpis.hpp"

using namespace dieselmpc;
using namespace dieselmpc::study;
using namespace dieselmpc::study::testing;
namespace fs = std::filesystem;

namespace {

// Every target met, each at its threshold where there is one to sit on:
//   C's time above the soot limit exactly half the baseline's; B's cumulative NOx exactly 15 % below; A's peak soot
//   just under the opacimeter's 99.9 %; the baseline's and D's tip-in NN peaks exactly +15 %, A's exactly -15 %,
//   against the physics model's; D's EGR command oscillating for 4.99 % of the idle time (limit 5 %).
std::vector<RunResult> all_met() {
  std::vector<RunResult> v;
  const auto phys = emis(900, 450, 2.5, 40, 180);
  for (Scenario s : {Scenario::Ftp, Scenario::Whtc}) {
    v.push_back(run(s, Tuning::Baseline, emis(1000, 500, 3.0, 50, 200), phys));
    v.push_back(run(s, Tuning::A, emis(980, 500, 3.1, 99.89, 210), emis(880, 450, 2.6, 41, 190)));
    v.push_back(run(s, Tuning::B, emis(850, 520, 3.2, 55, 190), emis(800, 440, 2.7, 42, 170)));
    v.push_back(run(s, Tuning::C, emis(990, 510, 2.0, 49.999, 100), emis(890, 455, 1.5, 30, 80)));
    v.push_back(run(s, Tuning::D, emis(999.9, 505, 2.999, 45, 0), emis(880, 450, 1.4, 35, 70)));
  }
  // The EGR command at idle: every cycle run below the 5 % limit, D just below it.
  for (auto& r : v) r.idle_egr = kpi::IdleOscillationKpi{200, r.tuning == Tuning::D ? 4.99 : 0.5};
  v.push_back(run(Scenario::StepRamp, Tuning::Baseline, emis(100, 115, 1, 5), emis(100, 100, 1, 5)));
  v.push_back(run(Scenario::StepRamp, Tuning::A, emis(100, 85, 1, 5), emis(100, 100, 1, 5)));
  v.push_back(run(Scenario::StepRamp, Tuning::B, emis(100, 100, 1, 5), emis(100, 100, 1, 5)));
  v.push_back(run(Scenario::StepRamp, Tuning::C, emis(100, 50, 1, 5), emis(100, 50, 1, 5)));
  v.push_back(run(Scenario::StepRamp, Tuning::D, emis(100, 115, 1, 5), emis(100, 100, 1, 5)));
  return v;
}

RunResult& find(std::vector<RunResult>& v, Scenario s, Tuning t) {
  for (auto& r : v)
    if (r.scenario == s && r.tuning == t) return r;
  throw std::logic_error("test: no such run");
}

const TargetCheck& check(const std::vector<TargetCheck>& cs, Target tg, Scenario s, Tuning t,
                         std::string_view quantity = {}) {
  for (const auto& c : cs)
    if (c.target == tg && c.scenario == s && c.tuning == t && (quantity.empty() || c.quantity == quantity)) return c;
  throw std::logic_error("test: no such check");
}

int count(const std::vector<TargetCheck>& cs, Verdict v) {
  int n = 0;
  for (const auto& c : cs) n += c.verdict == v;
  return n;
}

}  // namespace

TEST(Item5Targets, EveryCheckOfEveryTargetIsThere) {
  const auto cs = item5_targets(all_met());
  // 4 soot-limit times, 10 cycle peaks, 4 peak-soot changes, 2 B NOx cuts, 2 x 2 D rows, 5 tip-ins, 10 idles.
  ASSERT_EQ(cs.size(), 4u + 10 + 4 + 2 + 4 + 5 + 10);
  for (const auto& s : summarize(cs)) {
    EXPECT_EQ(s.not_met, 0) << description(s.target);
    EXPECT_EQ(s.no_run, 0) << description(s.target);
    EXPECT_GT(s.met, 0) << description(s.target);
  }
}

TEST(Item5Targets, MetExactlyAtEachThreshold) {
  const auto cs = item5_targets(all_met());
  EXPECT_EQ(count(cs, Verdict::Met), static_cast<int>(cs.size()));
  const auto& half = check(cs, Target::SootLimitTimeHalved, Scenario::Ftp, Tuning::C);
  EXPECT_DOUBLE_EQ(half.value, -50.0);
  EXPECT_DOUBLE_EQ(half.threshold, -50.0);
  EXPECT_DOUBLE_EQ(half.physics_value, 100.0 * (80.0 - 180.0) / 180.0);
  const auto& b = check(cs, Target::BNoxCut, Scenario::Whtc, Tuning::B);
  EXPECT_NEAR(b.value, -15.0, 1e-12);
  EXPECT_EQ(b.verdict, Verdict::Met);
  EXPECT_DOUBLE_EQ(check(cs, Target::NoPeakPinned, Scenario::Whtc, Tuning::A).value, 99.89);
  EXPECT_DOUBLE_EQ(check(cs, Target::NoPeakPinned, Scenario::Whtc, Tuning::A).physics_value, 41.0);
  const auto& tip = check(cs, Target::TipInNnVsPhysics, Scenario::StepRamp, Tuning::Baseline);
  EXPECT_NEAR(tip.value, 15.0, 1e-12);
  EXPECT_DOUBLE_EQ(tip.physics_value, 100.0);
  EXPECT_NEAR(check(cs, Target::TipInNnVsPhysics, Scenario::StepRamp, Tuning::A).value, -15.0, 1e-12);
  // D's time above the limit is 0: at most half of 200 s.
  EXPECT_DOUBLE_EQ(check(cs, Target::SootLimitTimeHalved, Scenario::Whtc, Tuning::D).value, -100.0);
}

TEST(Item5Targets, EachTargetNotMetOneStepPastItsThreshold) {
  auto v = all_met();
  find(v, Scenario::Ftp, Tuning::C).emissions.soot_violation_s = 100.5;   // more than half of 200 s
  find(v, Scenario::Whtc, Tuning::A).emissions.peak_soot_pct = 99.9;      // at the opacimeter's full scale: pinned
  find(v, Scenario::Whtc, Tuning::C).emissions.peak_soot_pct = 50.0;      // the baseline's: not lower
  find(v, Scenario::Ftp, Tuning::B).emissions.cumulative_NOx_ppm_s = 850.5;  // 14.95 % below
  find(v, Scenario::Whtc, Tuning::D).emissions.cumulative_NOx_ppm_s = 1000;  // the baseline's
  find(v, Scenario::Ftp, Tuning::D).emissions.average_soot_pct = 3.001;      // above the baseline's
  find(v, Scenario::StepRamp, Tuning::Baseline).emissions.peak_NOx_ppm = 115.01;  // +15.01 %
  find(v, Scenario::StepRamp, Tuning::A).emissions.peak_NOx_ppm = 84.99;          // -15.01 %
  find(v, Scenario::Whtc, Tuning::D).idle_egr->oscillating_pct = 5.0;              // at the limit: not below it
  const auto cs = item5_targets(v);
  EXPECT_EQ(check(cs, Target::SootLimitTimeHalved, Scenario::Ftp, Tuning::C).verdict, Verdict::NotMet);
  EXPECT_EQ(check(cs, Target::SootLimitTimeHalved, Scenario::Ftp, Tuning::D).verdict, Verdict::Met);
  EXPECT_EQ(check(cs, Target::NoPeakPinned, Scenario::Whtc, Tuning::A).verdict, Verdict::NotMet);
  EXPECT_EQ(check(cs, Target::NoPeakPinned, Scenario::Ftp, Tuning::A).verdict, Verdict::Met);
  EXPECT_EQ(check(cs, Target::PeakSootLowered, Scenario::Whtc, Tuning::C).verdict, Verdict::NotMet);
  EXPECT_DOUBLE_EQ(check(cs, Target::PeakSootLowered, Scenario::Whtc, Tuning::C).value, 0.0);
  EXPECT_EQ(check(cs, Target::BNoxCut, Scenario::Ftp, Tuning::B).verdict, Verdict::NotMet);
  EXPECT_EQ(check(cs, Target::BNoxCut, Scenario::Whtc, Tuning::B).verdict, Verdict::Met);
  EXPECT_EQ(check(cs, Target::DLowersNoxAndSoot, Scenario::Whtc, Tuning::D, "cumulative NOx").verdict, Verdict::NotMet);
  EXPECT_EQ(check(cs, Target::DLowersNoxAndSoot, Scenario::Whtc, Tuning::D, "average soot").verdict, Verdict::Met);
  EXPECT_EQ(check(cs, Target::DLowersNoxAndSoot, Scenario::Ftp, Tuning::D, "average soot").verdict, Verdict::NotMet);
  EXPECT_EQ(check(cs, Target::DLowersNoxAndSoot, Scenario::Ftp, Tuning::D, "cumulative NOx").verdict, Verdict::Met);
  EXPECT_EQ(check(cs, Target::TipInNnVsPhysics, Scenario::StepRamp, Tuning::Baseline).verdict, Verdict::NotMet);
  EXPECT_EQ(check(cs, Target::TipInNnVsPhysics, Scenario::StepRamp, Tuning::A).verdict, Verdict::NotMet);
  EXPECT_EQ(check(cs, Target::TipInNnVsPhysics, Scenario::StepRamp, Tuning::D).verdict, Verdict::Met);
  EXPECT_EQ(check(cs, Target::NoIdleEgrOscillation, Scenario::Whtc, Tuning::D).verdict, Verdict::NotMet);
  EXPECT_EQ(check(cs, Target::NoIdleEgrOscillation, Scenario::Ftp, Tuning::D).verdict, Verdict::Met);
  // Exactly one miss per row changed above, every other check still met.
  EXPECT_EQ(count(cs, Verdict::NotMet), 9);
  for (const auto& s : summarize(cs)) {
    EXPECT_GT(s.not_met, 0) << description(s.target);
    EXPECT_EQ(s.met + s.not_met, s.target == Target::NoPeakPinned || s.target == Target::NoIdleEgrOscillation ? 10
                                  : s.target == Target::TipInNnVsPhysics ? 5
                                  : s.target == Target::BNoxCut          ? 2
                                                                         : 4)
        << description(s.target);
  }
}

TEST(Item5Targets, PhysicsOpinionIsReportedNotJudged) {
  auto v = all_met();
  // The physics model says C's peak soot rises: the network's figure decides, the physics one is beside it.
  find(v, Scenario::Ftp, Tuning::C).physics->peak_soot_pct = 45;
  const auto cs = item5_targets(v);
  const auto& c = check(cs, Target::PeakSootLowered, Scenario::Ftp, Tuning::C);
  EXPECT_EQ(c.verdict, Verdict::Met);
  EXPECT_DOUBLE_EQ(c.physics_value, 12.5);
  EXPECT_NE(c.physics_figure.find("would not be met"), std::string::npos) << c.physics_figure;
}

TEST(Item5Targets, MissingRunsAndPhysicsAreNotJudged) {
  auto v = all_met();
  std::erase_if(v, [](const RunResult& r) { return r.scenario == Scenario::Whtc && r.tuning == Tuning::D; });
  find(v, Scenario::StepRamp, Tuning::B).physics.reset();
  const auto cs = item5_targets(v);
  EXPECT_EQ(check(cs, Target::SootLimitTimeHalved, Scenario::Whtc, Tuning::D).verdict, Verdict::NoRun);
  EXPECT_TRUE(std::isnan(check(cs, Target::SootLimitTimeHalved, Scenario::Whtc, Tuning::D).value));
  EXPECT_EQ(check(cs, Target::DLowersNoxAndSoot, Scenario::Whtc, Tuning::D, "average soot").verdict, Verdict::NoRun);
  EXPECT_EQ(check(cs, Target::TipInNnVsPhysics, Scenario::StepRamp, Tuning::B).verdict, Verdict::NoRun);
  EXPECT_EQ(check(cs, Target::TipInNnVsPhysics, Scenario::StepRamp, Tuning::B).figure, "no physics model in the run");
  // No idle recorded, or none found: not judged.
  find(v, Scenario::Ftp, Tuning::A).idle_egr.reset();
  find(v, Scenario::Ftp, Tuning::B).idle_egr->idle_s = 0;
  const auto idle = item5_targets(v);
  EXPECT_EQ(check(idle, Target::NoIdleEgrOscillation, Scenario::Ftp, Tuning::A).figure, "no EGR command or speed recorded");
  EXPECT_EQ(check(idle, Target::NoIdleEgrOscillation, Scenario::Ftp, Tuning::B).figure, "no idle phase in the run");
  EXPECT_EQ(check(idle, Target::NoIdleEgrOscillation, Scenario::Ftp, Tuning::B).verdict, Verdict::NoRun);
  // A cycle run that was not made is not judged on its peak or idle either: 10 rows each, 9 met, the missing one
  // "no run"; so neither target reads plain "met".
  EXPECT_EQ(check(cs, Target::NoPeakPinned, Scenario::Whtc, Tuning::D).verdict, Verdict::NoRun);
  EXPECT_EQ(check(cs, Target::NoPeakPinned, Scenario::Whtc, Tuning::D).figure, "no run");
  EXPECT_EQ(check(cs, Target::NoIdleEgrOscillation, Scenario::Whtc, Tuning::D).verdict, Verdict::NoRun);
  for (const auto& s : summarize(cs))
    if (s.target == Target::NoPeakPinned || s.target == Target::NoIdleEgrOscillation) {
      EXPECT_EQ(s.met, 9) << description(s.target);
      EXPECT_EQ(s.no_run, 1) << description(s.target);
    }
  // Without the baselines nothing against them is judged.
  std::erase_if(v, [](const RunResult& r) { return r.tuning == Tuning::Baseline && r.scenario != Scenario::StepRamp; });
  const auto none = item5_targets(v);
  EXPECT_EQ(check(none, Target::BNoxCut, Scenario::Ftp, Tuning::B).verdict, Verdict::NoRun);
  EXPECT_EQ(check(none, Target::BNoxCut, Scenario::Ftp, Tuning::B).figure, "no baseline (w/o EMPC) run");
  EXPECT_EQ(count(none, Verdict::NotMet), 0);
}

// A run that failed (the study drops it before the targets, outputs.cpp) leaves every target that asked for it not
// judged: here a crashed WHTC EMPC-D, whose peak and idle were once skipped so that both targets read "met".
TEST(Item5Targets, FailedRunIsNotJudgedAndNoTargetReadsMet) {
  auto v = all_met();
  std::erase_if(v, [](const RunResult& r) { return r.scenario == Scenario::Whtc && r.tuning == Tuning::D; });
  const auto cs = item5_targets(v);
  for (Target t : {Target::SootLimitTimeHalved, Target::NoPeakPinned, Target::DLowersNoxAndSoot,
                   Target::PeakSootLowered, Target::NoIdleEgrOscillation}) {
    const auto& c = check(cs, t, Scenario::Whtc, Tuning::D);
    EXPECT_EQ(c.verdict, Verdict::NoRun) << description(t);
    EXPECT_TRUE(std::isnan(c.value)) << description(t);
  }
  for (const auto& s : summarize(cs)) {
    EXPECT_EQ(s.not_met, 0) << description(s.target);
    const bool needs_whtc_d = s.target != Target::BNoxCut && s.target != Target::TipInNnVsPhysics;
    EXPECT_EQ(s.no_run > 0, needs_whtc_d) << description(s.target);
  }
  const std::string md = targets_markdown(cs);
  for (Target t : {Target::NoPeakPinned, Target::NoIdleEgrOscillation}) {
    const std::string head = "| " + std::string(description(t)) + " |";
    const auto row = md.find(head);
    ASSERT_NE(row, std::string::npos) << md;
    const std::string line = md.substr(row, md.find('\n', row) - row);
    EXPECT_NE(line.find("**met where judged** (9 of 9), 1 not judged"), std::string::npos) << line;
    EXPECT_EQ(line.find("| **met** |"), std::string::npos) << line;
  }
  // The CSV: the missing run's rows are nan, not 1.
  const csv::Table t = targets_csv(cs);
  int nan_rows = 0;
  for (std::size_t i = 0; i < t.rows(); ++i) nan_rows += std::isnan(t.column("met")[i]);
  EXPECT_EQ(nan_rows, 6);  // soot-limit time, peak, peak lowered, D's NOx and soot, idle
}

TEST(Item5Targets, ZeroBaselineTimeNeedsZeroAndPrintsNoPercent) {
  auto v = all_met();
  find(v, Scenario::Ftp, Tuning::Baseline).emissions.soot_violation_s = 0;
  find(v, Scenario::Ftp, Tuning::C).emissions.soot_violation_s = 0.1;
  find(v, Scenario::Ftp, Tuning::D).emissions.soot_violation_s = 0;
  const auto cs = item5_targets(v);
  EXPECT_EQ(check(cs, Target::SootLimitTimeHalved, Scenario::Ftp, Tuning::C).verdict, Verdict::NotMet);
  EXPECT_EQ(check(cs, Target::SootLimitTimeHalved, Scenario::Ftp, Tuning::D).verdict, Verdict::Met);
  EXPECT_TRUE(std::isnan(check(cs, Target::SootLimitTimeHalved, Scenario::Ftp, Tuning::D).value));
  EXPECT_NE(check(cs, Target::SootLimitTimeHalved, Scenario::Ftp, Tuning::D).figure.find("zero baseline"),
            std::string::npos);
}

TEST(Item5Targets, DuplicateRunRefused) {
  auto v = all_met();
  v.push_back(v.front());
  EXPECT_THROW(item5_targets(v), StudyError);
}

// Session 9's shipped figures (README, out/tables.md of main 57d2944): the two targets the README judged not met by
// hand come out not met, the rest met.
TEST(Item5Targets, SessionNineShippedFiguresJudgedAsTheReadme) {
  std::vector<RunResult> v;
  auto cyc = [&](Scenario s, Tuning t, double cum, double avg, double peak, double viol) {
    v.push_back(run(s, t, emis(cum, 2000, avg, peak, viol)));
  };
  cyc(Scenario::Ftp, Tuning::Baseline, 362775, 3.495, 54.95, 279.0);
  cyc(Scenario::Ftp, Tuning::B, 362775 * (1 - 0.17459), 3.495 * (1 - 0.05331), 54.95 * 1.03618, 250);
  cyc(Scenario::Ftp, Tuning::C, 362775 * (1 - 0.11128), 3.495 * (1 - 0.45280), 54.95 * (1 - 0.02266), 122.9);
  cyc(Scenario::Ftp, Tuning::D, 362775 * (1 - 0.17249), 3.495 * (1 - 0.44740), 54.95 * 1.07889, 113.3);
  cyc(Scenario::Whtc, Tuning::Baseline, 555514, 3.522, 59.58, 285.3);
  cyc(Scenario::Whtc, Tuning::B, 555514 * (1 - 0.16928), 3.522 * 1.11504, 59.58 * 1.11934, 270);
  cyc(Scenario::Whtc, Tuning::C, 555514 * (1 - 0.03897), 3.522 * (1 - 0.58812), 59.58 * (1 - 0.31436), 116.8);
  cyc(Scenario::Whtc, Tuning::D, 555514 * (1 - 0.14901), 3.522 * (1 - 0.58538), 59.58 * (1 - 0.19541), 103.0);
  const double nn[] = {813, 980, 895, 931, 652}, ph[] = {677, 937, 646, 924, 625};
  for (Tuning t : kTunings) {
    const int i = code(t);
    v.push_back(run(Scenario::StepRamp, t, emis(1, nn[i], 1, 1), emis(1, ph[i], 1, 1)));
  }
  const auto sums = summarize(item5_targets(v));
  auto of = [&](Target t) { return sums[static_cast<int>(t)]; };
  EXPECT_EQ(of(Target::SootLimitTimeHalved).met, 4);
  EXPECT_EQ(of(Target::NoPeakPinned).met, 8);
  EXPECT_EQ(of(Target::PeakSootLowered).met, 3);  // D's FTP +7.9 %
  EXPECT_EQ(of(Target::BNoxCut).met, 2);
  EXPECT_EQ(of(Target::DLowersNoxAndSoot).met, 4);
  EXPECT_EQ(of(Target::TipInNnVsPhysics).met, 3);  // baseline +20 %, B +39 %
  EXPECT_EQ(of(Target::TipInNnVsPhysics).not_met, 2);
}

TEST(Item5Targets, MarkdownSaysEachTargetAndEveryCheck) {
  auto v = all_met();
  find(v, Scenario::Ftp, Tuning::D).emissions.peak_soot_pct = 51;  // D's FTP peak rises: 3 of 4
  const auto cs = item5_targets(v);
  const std::string md = targets_markdown(cs);
  EXPECT_EQ(md.rfind("**Issue 12 item 5 targets**", 0), 0u) << md;
  // The per-target table: each check's figure and the verdict.
  EXPECT_NE(md.find("| " + std::string(description(Target::PeakSootLowered)) + " | FTP EMPC-C \xE2\x86\x93 0.002%; FTP EMPC-D "
                    "\xE2\x86\x91 2.000%; WHTC EMPC-C \xE2\x86\x93 0.002%; WHTC EMPC-D \xE2\x86\x93 10.000% | "),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("| < the baseline's | **not met** (3 of 4) |"), std::string::npos) << md;
  EXPECT_NE(md.find("| " + std::string(description(Target::BNoxCut)) + " | FTP EMPC-B \xE2\x86\x93 15.000%; WHTC EMPC-B "
                    "\xE2\x86\x93 15.000% | "),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("| **met** |"), std::string::npos) << md;
  EXPECT_NE(md.find("step/ramp w/o EMPC +15.0 %; step/ramp EMPC-A \xE2\x88\x92" "15.0 %"), std::string::npos) << md;
  // One table row per check, plus header and separator.
  int rows = 0;
  std::istringstream in(md);
  for (std::string line; std::getline(in, line);) rows += !line.empty() && line[0] == '|';
  EXPECT_EQ(rows, static_cast<int>(cs.size()) + 2 + std::size(kTargets) + 2);
  EXPECT_NE(md.find("| peak soot lowered | FTP EMPC-D | peak soot | 51.00 % against 50.00: \xE2\x86\x91 2.000% |"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("| within \xC2\xB1" "15 % | yes |"), std::string::npos) << md;
  // Every row has its table's header's cells (5, then 7): no '|' inside a cell.
  std::istringstream again(md);
  int row = 0;
  for (std::string line; std::getline(again, line);)
    if (!line.empty() && line[0] == '|') {
      EXPECT_EQ(std::count(line.begin(), line.end(), '|'), row++ < int(std::size(kTargets)) + 2 ? 6 : 8) << line;
    }
}

TEST(Item5Targets, CsvCarriesEveryCheckReadableBack) {
  auto v = all_met();
  find(v, Scenario::Ftp, Tuning::B).emissions.cumulative_NOx_ppm_s = 900;
  const auto cs = item5_targets(v);
  const fs::path f = fs::temp_directory_path() / ("dmpc_targets_" + std::to_string(::getpid()) + ".csv");
  csv::write_csv(f, targets_csv(cs), {"test"});
  const csv::Table back = csv::read_csv(f);
  fs::remove(f);
  ASSERT_EQ(back.rows(), cs.size());
  for (std::size_t i = 0; i < cs.size(); ++i) {
    EXPECT_EQ(back.column("target")[i], static_cast<int>(cs[i].target));
    EXPECT_EQ(back.column("met")[i], cs[i].verdict == Verdict::Met ? 1.0 : 0.0);
  }
  const auto& b = check(cs, Target::BNoxCut, Scenario::Ftp, Tuning::B);
  const std::size_t row = static_cast<std::size_t>(&b - cs.data());
  EXPECT_DOUBLE_EQ(back.column("value")[row], -10.0);
  EXPECT_DOUBLE_EQ(back.column("threshold")[row], -15.0);
}
