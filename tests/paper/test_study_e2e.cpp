// A shortened study end to end: the three scenarios, 60 s after each warm-up, for the baseline and
// EMPC-B, two runs at a time. Every output file is there; the Markdown and CSV tables parse back and hold
// every cell; the table values equal a second implementation of the KPIs on the written time series.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/paper/targets.hpp"
#include "dieselmpc/paper/outputs.hpp"
#include "dieselmpc/paper/study_runner.hpp"
#include "paper_testkit.hpp"
#include "dieselmpc/plot/figure.hpp"

using namespace dieselmpc;
using namespace paper_test;
using study::Scenario;
using study::Tuning;

namespace {

// Trapezoid and maximum over the samples with t >= t0 (t0 lies on a sample: warm-ups are multiples of h).
struct HandKpi {
  double integral = 0, peak = -1e300, average = 0, duration = 0;
};
HandKpi hand_kpi(const csv::Table& t, const std::string& col, double t0) {
  const auto& time = t.column("time");
  const auto& v = t.column(col);
  HandKpi k;
  for (std::size_t i = 0; i < time.size(); ++i) {
    if (time[i] < t0 - 1e-9) continue;
    k.peak = std::max(k.peak, v[i]);
    if (i + 1 < time.size()) k.integral += 0.5 * (v[i] + v[i + 1]) * (time[i + 1] - time[i]);
  }
  k.duration = time.back() - t0;
  k.average = k.integral / k.duration;
  return k;
}

double value_of(const csv::Table& t, const std::string& col, double tuning_code) {
  const auto& tu = t.column("tuning");
  for (std::size_t r = 0; r < t.rows(); ++r)
    if (tu[r] == tuning_code) return t.column(col)[r];
  ADD_FAILURE() << "no row for tuning " << tuning_code << " in " << t.source;
  return NAN;
}

}  // namespace

TEST(PaperStudy, ShortenedStudyEndToEnd) {
  Scratch s;
  auto o = shipped_options(s / "out");
  o.tunings = {Tuning::Baseline, Tuning::B};
  o.duration_s = 60;
  o.jobs = 2;
  const paper::StudyPlan plan = paper::make_plan(o);
  const auto inputs = paper::write_inputs(plan);
  const paper::StudyRun st = paper::run_study(plan, nullptr);
  const paper::Outputs out = paper::write_outputs(plan, st);

  ASSERT_EQ(st.runs.size(), 6u);
  for (const auto& r : st.runs) {
    SCOPED_TRACE(r.csv.string());
    EXPECT_TRUE(r.ok) << r.error;
    ASSERT_TRUE(r.result.has_value());
    EXPECT_GT(r.summary.real_time_factor, 0);
    ASSERT_EQ(r.components.size(), 4u);
    // Every component's doStep time is recorded (no timing compared across clocks or against a bound: the
    // project's rules, and a loaded machine makes such comparisons flaky).
    for (const auto& c : r.components) {
      EXPECT_GT(c.do_step_s, 0) << c.component;
      EXPECT_TRUE(std::isfinite(c.do_step_s)) << c.component;
    }
    EXPECT_GT(r.summary.wall_seconds, 0);
    // The soot limit of the violation time: the tuning's soot_max, as the controller was initialized.
    const auto& values = plan.tuning(r.tuning).values;
    const auto sm = std::find_if(values.begin(), values.end(), [](const auto& v) { return v.name == "soot_max"; });
    ASSERT_NE(sm, values.end());
    EXPECT_EQ(r.soot_max_pct, std::stod(sm->value));
  }
  EXPECT_TRUE(out.problems.empty()) << out.problems.front();

  // Every file.
  const fs::path d = o.out_dir;
  std::vector<fs::path> expected{d / "tables.md", d / "table2.csv", d / "table3.csv", d / "table4.csv", d / "table5.csv",
                                 d / "runs.csv", d / "physics.csv", d / "targets.csv", d / "summary.md", d / "summary.csv", d / "report.md"};
  for (const char* f : {"step_ramp_emissions_no_soot_limit", "ftp_emissions", "whtc_emissions"}) {
    expected.push_back(d / "figures" / (std::string(f) + ".png"));
    expected.push_back(d / "figures" / (std::string(f) + "_physics.png"));
  }
  for (const char* sc : {"step_ramp", "whtc", "ftp"}) {
    expected.push_back(d / "inputs" / (std::string(sc) + "_inputs.csv"));
    for (const char* tu : {"baseline", "empc_b"}) {
      expected.push_back(d / "runs" / (std::string(sc) + "_" + tu + ".csv"));
      expected.push_back(d / "figures" / ("airpath_" + std::string(sc) + "_" + tu + ".png"));
    }
  }
  for (const auto& f : expected) EXPECT_TRUE(fs::is_regular_file(f)) << f;
  // No figure for C/D on the step/ramp case: they were not run.
  EXPECT_FALSE(fs::exists(d / "figures/step_ramp_emissions_soot_limit.png"));
  for (const auto& f : expected) {
    if (f.extension() != ".png") continue;
    const auto img = plot::read_png(f);
    EXPECT_EQ(img.width, 1000) << f;
    const std::string pdf = read_text(fs::path(f).replace_extension(".pdf"));  // the vector copy beside it
    EXPECT_EQ(pdf.rfind("%PDF-", 0), 0u) << f;
  }

  // Time series: the whole run at the communication step, the study's columns.
  for (const auto& r : st.runs) {
    const csv::Table t = csv::read_csv(r.csv);
    const double stop = plan.scenario(r.scenario).stop_s;
    EXPECT_EQ(t.rows(), static_cast<std::size_t>(std::lround(stop / 0.05)) + 1) << r.csv;
    EXPECT_DOUBLE_EQ(t.column("time").back(), stop);
    for (const auto& c : plan.recorded) EXPECT_TRUE(t.find(c)) << c << " in " << r.csv;
  }

  // Markdown: Tables 2-5, then the per-run, physics and the two item-5 target tables, every row as wide as its header, no
  // empty cell.
  const auto md = markdown_tables(read_text(d / "tables.md"));
  ASSERT_EQ(md.size(), 8u);
  for (const auto& t : md) {
    ASSERT_GE(t.size(), 2u);
    for (const auto& row : t) {
      EXPECT_EQ(row.size(), t[0].size());
      for (const auto& c : row) EXPECT_FALSE(c.empty()) << t[0][0];
    }
  }
  // Tables 2-5: header + baseline + EMPC-B; 1 + 3 columns per metric and scenario (ours, paper, agrees).
  for (int k = 0; k < 4; ++k) {
    ASSERT_EQ(md[k].size(), 3u);
    EXPECT_EQ(md[k][1][0], "w/o EMPC (baseline)");
    EXPECT_EQ(md[k][2][0], "EMPC-B");
    EXPECT_EQ(md[k][0].size(), k < 2 ? 7u : 13u);  // step/ramp: 2 metrics; cycles: 2 metrics x FTP, WHTC
    for (std::size_t c = 3; c < md[k][2].size(); c += 3) EXPECT_TRUE(md[k][2][c] == "yes" || md[k][2][c] == "no") << md[k][2][c];
  }
  EXPECT_EQ(md[4].size(), 7u);  // per run: header + 6 runs
  EXPECT_EQ(md[5].size(), 7u);  // physics second opinion

  // CSV tables: our values against a second implementation on the written time series; the paper's
  // column and the agreement flag consistent with the signs.
  const csv::Table t2 = csv::read_csv(d / "table2.csv"), t3 = csv::read_csv(d / "table3.csv"),
                   t4 = csv::read_csv(d / "table4.csv"), t5 = csv::read_csv(d / "table5.csv");
  const csv::Table base = csv::read_csv(d / "runs/step_ramp_baseline.csv"), b = csv::read_csv(d / "runs/step_ramp_empc_b.csv");
  const HandKpi nox0 = hand_kpi(base, "nn.NOx", 30), nox2 = hand_kpi(b, "nn.NOx", 30);
  EXPECT_NEAR(value_of(t2, "cumulative_NOx_step_ramp", 0), nox0.integral, 1e-9 * std::abs(nox0.integral));
  EXPECT_NEAR(value_of(t2, "cumulative_NOx_step_ramp", 2), nox2.integral, 1e-9 * std::abs(nox2.integral));
  EXPECT_NEAR(value_of(t2, "peak_NOx_step_ramp", 2), nox2.peak, 1e-9 * std::abs(nox2.peak));
  EXPECT_NEAR(value_of(t2, "cumulative_NOx_step_ramp_change", 2), 100 * (nox2.integral - nox0.integral) / std::abs(nox0.integral), 1e-7);
  EXPECT_NEAR(value_of(t3, "average_soot_step_ramp", 2), hand_kpi(b, "nn.soot", 30).average, 1e-9);
  const csv::Table whtc_b = csv::read_csv(d / "runs/whtc_empc_b.csv");
  EXPECT_NEAR(value_of(t4, "cumulative_NOx_WHTC", 2), hand_kpi(whtc_b, "nn.NOx", 100).integral,
              1e-9 * std::abs(hand_kpi(whtc_b, "nn.NOx", 100).integral));
  EXPECT_NEAR(value_of(t5, "peak_soot_WHTC", 2), hand_kpi(whtc_b, "nn.soot", 100).peak, 1e-9);
  struct Col {
    const csv::Table* t;
    std::string key;
    Scenario s;
    study::Metric m;
  };
  for (const Col& c : std::vector<Col>{{&t2, "cumulative_NOx_step_ramp", Scenario::StepRamp, study::Metric::CumulativeNOx},
                                       {&t3, "peak_soot_step_ramp", Scenario::StepRamp, study::Metric::PeakSoot},
                                       {&t4, "peak_NOx_FTP", Scenario::Ftp, study::Metric::PeakNOx},
                                       {&t5, "average_soot_WHTC", Scenario::Whtc, study::Metric::AverageSoot}}) {
    SCOPED_TRACE(c.key);
    ASSERT_EQ(c.t->rows(), 2u);
    EXPECT_EQ(value_of(*c.t, c.key + "_change", 0), 0.0);
    EXPECT_TRUE(std::isnan(value_of(*c.t, c.key + "_paper", 0)));
    const double paper = value_of(*c.t, c.key + "_paper", 2), ours = value_of(*c.t, c.key + "_change", 2);
    EXPECT_EQ(paper, study::paper_change(c.s, Tuning::B, c.m)->change_pct);
    EXPECT_TRUE(std::isfinite(ours));
    EXPECT_EQ(value_of(*c.t, c.key + "_agrees", 2), (ours > 0) == (paper > 0) && ours != 0 ? 1.0 : 0.0);
  }

  // Per run: the KPI window is the 60 s after the warm-up; violation time and tracking errors in range.
  const csv::Table runs = csv::read_csv(d / "runs.csv");
  ASSERT_EQ(runs.rows(), 6u);
  for (std::size_t r = 0; r < runs.rows(); ++r) {
    for (std::size_t c = 0; c < runs.cols(); ++c) EXPECT_TRUE(std::isfinite(runs.data[c][r])) << runs.names[c] << " row " << r;
    EXPECT_NEAR(runs.column("window")[r], 60.0, 1e-9);
    EXPECT_GE(runs.column("soot_violation")[r], 0.0);
    EXPECT_LE(runs.column("soot_violation")[r], 60.0);
    EXPECT_GE(runs.column("p_im_rms")[r], 0.0);
    EXPECT_GE(runs.column("p_im_max_abs")[r], runs.column("p_im_rms")[r]);
    EXPECT_LE(runs.column("chi_egr_steady_time")[r], 60.0);
  }
  // Tracking RMS of EMPC-B's step/ramp run by hand: e = plant.p_im - mpc.p_im_adj, sqrt of the
  // trapezoidal mean of e^2 over the 60 s window.
  {
    const auto& time = b.column("time");
    const auto& act = b.column("plant.p_im");
    const auto& trg = b.column("mpc.p_im_adj");
    double sum = 0;
    for (std::size_t i = 0; i + 1 < time.size(); ++i) {
      if (time[i] < 30 - 1e-9) continue;
      const double e0 = act[i] - trg[i], e1 = act[i + 1] - trg[i + 1];
      sum += 0.5 * (e0 * e0 + e1 * e1) * (time[i + 1] - time[i]);  // docs/cycles.md: trapezoidal mean of e^2
    }
    const double rms = std::sqrt(sum / 60.0);
    double got = NAN;
    for (std::size_t r = 0; r < runs.rows(); ++r)
      if (runs.column("scenario")[r] == 0 && runs.column("tuning")[r] == 2) got = runs.column("p_im_rms")[r];
    EXPECT_NEAR(got, rms, 1e-9 * rms);
  }
  EXPECT_EQ(csv::read_csv(d / "physics.csv").rows(), 6u);

  // Summary: every run ok, timing split per component.
  const csv::Table sum = csv::read_csv(d / "summary.csv");
  ASSERT_EQ(sum.rows(), 6u);
  for (std::size_t r = 0; r < 6; ++r) {
    EXPECT_EQ(sum.column("ok")[r], 1.0);
    EXPECT_GT(sum.column("real_time_factor")[r], 0.0);
    EXPECT_GT(sum.column("do_step_plant")[r], 0.0);
    EXPECT_GT(sum.column("do_step_nn")[r], 0.0);
    EXPECT_GT(sum.column("do_step_mpc")[r], 0.0);
    EXPECT_GE(sum.column("master_and_recording")[r], 0.0);
    // CPU time of the run's thread and of each component's doSteps: recorded, finite and non-negative (the plant's
    // positive: it integrates). Not compared with the wall time or with each other: different clocks.
    EXPECT_GT(sum.column("cpu")[r], 0.0);
    EXPECT_GT(sum.column("wall")[r], 0.0);
    EXPECT_GT(sum.column("do_step_cpu_plant")[r], 0.0);
    for (const char* c : {"cpu", "wall", "do_step_cpu_plant", "do_step_cpu_nn", "do_step_cpu_mpc"}) {
      EXPECT_TRUE(std::isfinite(sum.column(c)[r])) << c;
      EXPECT_GE(sum.column(c)[r], 0.0) << c;
    }
  }
  // The report links every figure.
  const std::string report = read_text(d / "report.md");
  for (const auto& f : expected) {
    if (f.extension() != ".png") continue;
    EXPECT_NE(report.find(fs::relative(f, d).string()), std::string::npos) << f;
  }
  EXPECT_NE(report.find("## Tables"), std::string::npos);
  // The resources the four FMUs carry, before the runs (shipped_options compares with the checkout's resources/; whether
  // they are the same depends on the build being fresh, so only the rows are checked here: test_fmu_resources.cpp).
  const auto resources_at = report.find("## FMU resources");
  ASSERT_NE(resources_at, std::string::npos);
  EXPECT_LT(resources_at, report.find("## Runs"));
  ASSERT_EQ(plan.fmu_resources.fmus.size(), 4u);
  for (const auto& f : plan.fmu_resources.fmus) {
    EXPECT_TRUE(f.error.empty()) << f.error;
    for (const auto& e : f.entries)
      EXPECT_NE(report.find("| `" + f.fmu.string() + "` | `" + e.entry + "` |", resources_at), std::string::npos) << e.entry;
  }

  // Issue 12 item 5's targets, judged on the same KPIs: EMPC-B's NOx cut on each cycle is runs.csv's change; the
  // checks that need C or D are not judged (no run), and the report carries the section.
  EXPECT_NE(report.find("**Issue 12 item 5 targets**"), std::string::npos);
  const csv::Table targets = csv::read_csv(d / "targets.csv");
  auto runs_value = [&](double scenario, double tuning, const char* col) {
    for (std::size_t r = 0; r < runs.rows(); ++r)
      if (runs.column("scenario")[r] == scenario && runs.column("tuning")[r] == tuning) return runs.column(col)[r];
    return double(NAN);
  };
  int b_cuts = 0;
  for (std::size_t r = 0; r < targets.rows(); ++r) {
    const auto target = static_cast<study::Target>(static_cast<int>(targets.column("target")[r]));
    const double sc = targets.column("scenario")[r], tu = targets.column("tuning")[r];
    if (tu == study::code(study::Tuning::C) || tu == study::code(study::Tuning::D)) {
      EXPECT_TRUE(std::isnan(targets.column("met")[r])) << "row " << r;
    }
    // A peak target not met has its time-series figure, linked from the report.
    const bool peak_target = target == study::Target::TipInNnVsPhysics || target == study::Target::PeakSootLowered ||
                             target == study::Target::NoPeakPinned;
    if (peak_target && targets.column("met")[r] == 0.0) {
      const fs::path fig = fs::relative(
          paper::target_figure_file(o, target, static_cast<study::Scenario>(int(sc)), static_cast<study::Tuning>(int(tu))), d);
      EXPECT_TRUE(fs::is_regular_file(d / fig)) << fig;
      EXPECT_NE(report.find(fig.string()), std::string::npos) << fig;
    }
    if (target != study::Target::BNoxCut) continue;
    ++b_cuts;
    const double change = 100.0 * (runs_value(sc, 2, "cumulative_NOx") - runs_value(sc, 0, "cumulative_NOx")) /
                          runs_value(sc, 0, "cumulative_NOx");
    EXPECT_NEAR(targets.column("value")[r], change, 1e-9 * std::abs(change));
    EXPECT_EQ(targets.column("met")[r], change <= -15.0 ? 1.0 : 0.0);
  }
  EXPECT_EQ(b_cuts, 2);
}
