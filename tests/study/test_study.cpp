#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>

#include "dieselmpc/paper/tables.hpp"
#include "study_kpis.hpp"

using namespace dieselmpc;
using namespace dieselmpc::study;
using namespace dieselmpc::study::testing;
namespace fs = std::filesystem;

namespace {

const std::string kUp = "\xE2\x86\x91", kDown = "\xE2\x86\x93";

// Step/ramp case by hand: baseline 1000 ppm.s, 800 ppm, 2 %, 5 %.
std::vector<RunResult> step_ramp_runs() {
  return {run(Scenario::StepRamp, Tuning::Baseline, emis(1000, 800, 2.0, 5.0)),
          run(Scenario::StepRamp, Tuning::A, emis(990, 760, 2.02, 5.2)),    // -1 %, -5 %, +1 %, +4 %
          run(Scenario::StepRamp, Tuning::B, emis(1100, 720, 2.5, 4.0)),    // +10 %, -10 %, +25 %, -20 %
          run(Scenario::StepRamp, Tuning::C, emis(1010, 800, 1.9, 4.5)),    // +1 %, 0 %, -5 %, -10 %
          run(Scenario::StepRamp, Tuning::D, emis(950, 700, 2.2, 4.75))};   // -5 %, -12.5 %, +10 %, -5 %
}

// Markdown table lines ("| a | b |") split into trimmed cells.
std::vector<std::vector<std::string>> md_rows(const std::string& md) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(md);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] != '|') continue;
    std::vector<std::string> cells;
    std::size_t p = 1;
    while (p < line.size()) {
      const std::size_t q = line.find('|', p);
      if (q == std::string::npos) break;
      std::string c = line.substr(p, q - p);
      c.erase(0, c.find_first_not_of(' '));
      c.erase(c.find_last_not_of(' ') + 1);
      cells.push_back(c);
      p = q + 1;
    }
    rows.push_back(cells);
  }
  return rows;
}

csv::Table round_trip(const csv::Table& t) {
  std::ostringstream o;
  const fs::path f = fs::temp_directory_path() / ("dmpc_study_rt_" + std::to_string(::getpid()) + ".csv");
  csv::write_csv(f, t, csv_legend());
  auto back = csv::read_csv(f);
  fs::remove(f);
  return back;
}

}  // namespace

TEST(PaperData, EveryReportedCellAndOnlyThose) {
  int reported = 0;
  for (Scenario s : kScenarios)
    for (Tuning t : kTunings)
      for (Metric m : kMetrics) {
        const auto p = paper_change(s, t, m);
        const bool expected = t != Tuning::Baseline && (s == Scenario::StepRamp || t != Tuning::A);
        EXPECT_EQ(p.has_value(), expected) << name(s) << " " << name(t) << " " << name(m);
        reported += p.has_value();
      }
  EXPECT_EQ(reported, 4 * 4 + 2 * 3 * 4);
  // Spot checks against the paper's text (signs from its arrows).
  EXPECT_DOUBLE_EQ(paper_change(Scenario::StepRamp, Tuning::C, Metric::CumulativeNOx)->change_pct, 0.395);
  EXPECT_DOUBLE_EQ(paper_change(Scenario::StepRamp, Tuning::B, Metric::PeakSoot)->change_pct, 14.946);
  EXPECT_DOUBLE_EQ(paper_change(Scenario::Ftp, Tuning::C, Metric::PeakNOx)->change_pct, 6.6059);
  EXPECT_EQ(paper_change(Scenario::Ftp, Tuning::C, Metric::PeakNOx)->text, "6.6059");
  EXPECT_DOUBLE_EQ(paper_change(Scenario::Whtc, Tuning::B, Metric::CumulativeNOx)->change_pct, -38.644);
  EXPECT_DOUBLE_EQ(paper_change(Scenario::Whtc, Tuning::D, Metric::PeakSoot)->change_pct, -34.741);
  EXPECT_DOUBLE_EQ(paper_change(Scenario::Ftp, Tuning::D, Metric::AverageSoot)->change_pct, -3.262);
  EXPECT_EQ(paper_table_number(Scenario::Whtc, Metric::AverageSoot), 5);
  EXPECT_EQ(paper_table_number(Scenario::StepRamp, Metric::PeakNOx), 2);
}

TEST(PaperTables, Table2CellsChangesAndAgreement) {
  const auto runs = step_ramp_runs();
  const PaperTable t = paper_table(2, runs);
  EXPECT_EQ(t.tunings.size(), 5u);
  EXPECT_EQ(t.scenarios, std::vector{Scenario::StepRamp});
  EXPECT_EQ(t.cells.size(), 5u * 2);
  const auto& a = t.at(Tuning::A, Metric::CumulativeNOx, Scenario::StepRamp);
  EXPECT_NEAR(a.change_pct, -1.0, 1e-12);
  EXPECT_DOUBLE_EQ(a.value, 990);
  EXPECT_DOUBLE_EQ(a.baseline, 1000);
  EXPECT_EQ(a.agreement, Agreement::Agrees);  // paper: down 0.780 %
  const auto& b = t.at(Tuning::B, Metric::CumulativeNOx, Scenario::StepRamp);
  EXPECT_NEAR(b.change_pct, 10.0, 1e-12);
  EXPECT_EQ(b.agreement, Agreement::Disagrees);  // paper: down 6.695 %
  EXPECT_NEAR(t.at(Tuning::B, Metric::PeakNOx, Scenario::StepRamp).change_pct, -10.0, 1e-12);
  EXPECT_EQ(t.at(Tuning::B, Metric::PeakNOx, Scenario::StepRamp).agreement, Agreement::Agrees);
  EXPECT_EQ(t.at(Tuning::C, Metric::CumulativeNOx, Scenario::StepRamp).agreement, Agreement::Agrees);  // up 0.395
  // No change at all is neither up nor down: it does not agree with the paper's down 5.341 %.
  EXPECT_EQ(t.at(Tuning::C, Metric::PeakNOx, Scenario::StepRamp).change_pct, 0.0);
  EXPECT_EQ(t.at(Tuning::C, Metric::PeakNOx, Scenario::StepRamp).agreement, Agreement::Disagrees);
  EXPECT_NEAR(t.at(Tuning::D, Metric::PeakNOx, Scenario::StepRamp).change_pct, -12.5, 1e-12);
  EXPECT_EQ(t.at(Tuning::Baseline, Metric::PeakNOx, Scenario::StepRamp).agreement, Agreement::Reference);
  EXPECT_DOUBLE_EQ(t.at(Tuning::Baseline, Metric::PeakNOx, Scenario::StepRamp).value, 800);
}

TEST(PaperTables, Table3SootDirections) {
  const auto runs = step_ramp_runs();
  const PaperTable t = paper_table(3, runs);
  ASSERT_EQ(t.metrics, (std::vector{Metric::AverageSoot, Metric::PeakSoot}));
  // paper: A up/up, B up/up, C down/down, D up/down
  const std::pair<Tuning, std::array<Agreement, 2>> expect[] = {
      {Tuning::A, {Agreement::Agrees, Agreement::Agrees}},       // +1, +4
      {Tuning::B, {Agreement::Agrees, Agreement::Disagrees}},    // +25, -20
      {Tuning::C, {Agreement::Agrees, Agreement::Agrees}},       // -5, -10
      {Tuning::D, {Agreement::Agrees, Agreement::Agrees}}};      // +10, -5
  for (const auto& [tu, ag] : expect) {
    EXPECT_EQ(t.at(tu, Metric::AverageSoot, Scenario::StepRamp).agreement, ag[0]) << name(tu);
    EXPECT_EQ(t.at(tu, Metric::PeakSoot, Scenario::StepRamp).agreement, ag[1]) << name(tu);
  }
  EXPECT_NEAR(t.at(Tuning::B, Metric::AverageSoot, Scenario::StepRamp).change_pct, 25.0, 1e-12);
  EXPECT_NEAR(t.at(Tuning::A, Metric::AverageSoot, Scenario::StepRamp).change_pct, 1.0, 1e-9);
}

TEST(PaperTables, CycleTablesReportANotReportedAndOnlyScenariosWithRuns) {
  std::vector<RunResult> runs{
      run(Scenario::Ftp, Tuning::Baseline, emis(2000, 900, 4, 10)),
      run(Scenario::Ftp, Tuning::A, emis(1900, 950, 4.4, 9)),
      run(Scenario::Ftp, Tuning::B, emis(1800, 1000, 5, 12)),  // -10 %, +11.1 %, +25 %, +20 %
      run(Scenario::Whtc, Tuning::Baseline, emis(3000, 1000, 3, 8)),
      run(Scenario::Whtc, Tuning::B, emis(2000, 700, 3.6, 9)),  // -33.3 %, -30 %, +20 %, +12.5 %
  };
  const PaperTable t4 = paper_table(4, runs);
  EXPECT_EQ(t4.scenarios, (std::vector{Scenario::Ftp, Scenario::Whtc}));
  EXPECT_EQ(t4.tunings, (std::vector{Tuning::Baseline, Tuning::A, Tuning::B}));
  EXPECT_EQ(t4.cells.size(), 3u * 2 * 2);
  EXPECT_EQ(t4.at(Tuning::A, Metric::CumulativeNOx, Scenario::Ftp).agreement, Agreement::NotReported);
  EXPECT_NEAR(t4.at(Tuning::A, Metric::CumulativeNOx, Scenario::Ftp).change_pct, -5.0, 1e-12);
  EXPECT_EQ(t4.at(Tuning::A, Metric::CumulativeNOx, Scenario::Whtc).agreement, Agreement::NoRun);
  EXPECT_TRUE(std::isnan(t4.at(Tuning::A, Metric::CumulativeNOx, Scenario::Whtc).change_pct));
  EXPECT_EQ(t4.at(Tuning::B, Metric::PeakNOx, Scenario::Ftp).agreement, Agreement::Agrees);  // paper up 8.374
  EXPECT_EQ(t4.at(Tuning::B, Metric::PeakNOx, Scenario::Whtc).agreement, Agreement::Agrees);  // down 33.530
  EXPECT_NEAR(t4.at(Tuning::B, Metric::CumulativeNOx, Scenario::Whtc).change_pct, -100.0 / 3, 1e-9);
  const PaperTable t5 = paper_table(5, runs);
  EXPECT_EQ(t5.at(Tuning::B, Metric::PeakSoot, Scenario::Whtc).agreement, Agreement::Disagrees);  // paper down 7.238
  // Only FTP run: the table has FTP columns only.
  runs.erase(runs.begin() + 3, runs.end());
  EXPECT_EQ(paper_table(4, runs).scenarios, std::vector{Scenario::Ftp});
  EXPECT_EQ(paper_tables(runs).size(), 2u);  // 4 and 5, no step/ramp runs
  EXPECT_THROW(paper_table(2, runs), StudyError);
}

TEST(PaperTables, Errors) {
  auto runs = step_ramp_runs();
  auto dup = runs;
  dup.push_back(runs[1]);
  try {
    paper_table(2, dup);
    FAIL();
  } catch (const StudyError& e) {
    EXPECT_NE(std::string(e.what()).find("step/ramp / EMPC-A appears twice"), std::string::npos) << e.what();
  }
  auto nobase = std::vector(runs.begin() + 1, runs.end());
  try {
    paper_table(3, nobase);
    FAIL();
  } catch (const StudyError& e) {
    EXPECT_NE(std::string(e.what()).find("no baseline"), std::string::npos) << e.what();
  }
  auto zero = runs;
  zero[0].emissions.peak_NOx_ppm = 0;
  EXPECT_THROW(paper_table(2, zero), StudyError);
  EXPECT_THROW(paper_table(6, runs), StudyError);
  EXPECT_THROW(paper_table(4, runs), StudyError);  // no cycle runs
}

TEST(Markdown, Table2ParsesBackWithEveryCell) {
  const auto runs = step_ramp_runs();
  const std::string md = to_markdown(paper_table(2, runs));
  const auto rows = md_rows(md);
  ASSERT_EQ(rows.size(), 2u + 5);  // header, separator, baseline + A-D
  for (const auto& r : rows) EXPECT_EQ(r.size(), 1u + 2 * 3);
  EXPECT_EQ(rows[0][1], "Cumulative NOx [%]");
  EXPECT_EQ(rows[0][4], "Peak NOx [%]");
  EXPECT_EQ(rows[2][0], "w/o EMPC (baseline)");
  EXPECT_EQ(rows[2][1], "reference: 1000 ppm.s");
  EXPECT_EQ(rows[3][0], "EMPC-A");
  EXPECT_EQ(rows[3][1], kDown + " 1.000%");
  EXPECT_EQ(rows[3][2], kDown + " 0.780%");
  EXPECT_EQ(rows[3][3], "yes");
  EXPECT_EQ(rows[4][1], kUp + " 10.000%");
  EXPECT_EQ(rows[4][3], "no");
  EXPECT_EQ(rows[5][4], "= 0.000%");
  EXPECT_EQ(rows[6][4], kDown + " 12.500%");
}

TEST(Markdown, CycleTableNotReportedAndNoRun) {
  std::vector<RunResult> runs{run(Scenario::Ftp, Tuning::Baseline, emis(2000, 900, 4, 10)),
                              run(Scenario::Ftp, Tuning::A, emis(1900, 950, 4.4, 9)),
                              run(Scenario::Whtc, Tuning::Baseline, emis(3000, 1000, 3, 8)),
                              run(Scenario::Whtc, Tuning::C, emis(3030, 990, 2.7, 8.8))};
  const auto rows = md_rows(to_markdown(paper_table(4, runs)));
  ASSERT_EQ(rows.size(), 2u + 3);  // baseline, A, C
  for (const auto& r : rows) ASSERT_EQ(r.size(), 1u + 2 * 2 * 3);
  EXPECT_EQ(rows[0][1], "Cumulative NOx, FTP [%]");
  EXPECT_EQ(rows[0][4], "Cumulative NOx, WHTC [%]");
  EXPECT_EQ(rows[3][2], "not reported");  // A on FTP
  EXPECT_EQ(rows[3][4], "no run");        // A on WHTC
  EXPECT_EQ(rows[4][1], "no run");        // C on FTP
  EXPECT_EQ(rows[4][2], kUp + " 4.056%");
  EXPECT_EQ(rows[4][4], kUp + " 1.000%");  // C on WHTC, paper up 2.963
  EXPECT_EQ(rows[4][6], "yes");
}

TEST(Csv, PaperTableParsesBackWithTheExpectedShape) {
  const auto runs = step_ramp_runs();
  const csv::Table back = round_trip(to_csv(paper_table(2, runs)));
  ASSERT_EQ(back.rows(), 5u);
  ASSERT_EQ(back.cols(), 1u + 2 * 4);
  EXPECT_EQ(back.names[1], "cumulative_NOx_step_ramp");
  EXPECT_EQ(back.unit("cumulative_NOx_step_ramp"), "ppm.s");
  EXPECT_EQ(back.column("tuning"), (std::vector<double>{0, 1, 2, 3, 4}));
  const auto& ch = back.column("cumulative_NOx_step_ramp_change");
  EXPECT_EQ(ch[0], 0.0);
  EXPECT_NEAR(ch[1], -1.0, 1e-12);
  EXPECT_NEAR(ch[2], 10.0, 1e-12);
  const auto& paper = back.column("peak_NOx_step_ramp_paper");
  EXPECT_TRUE(std::isnan(paper[0]));
  EXPECT_DOUBLE_EQ(paper[2], -9.065);
  const auto& ag = back.column("cumulative_NOx_step_ramp_agrees");
  EXPECT_TRUE(std::isnan(ag[0]));
  EXPECT_EQ(ag[1], 1.0);
  EXPECT_EQ(ag[2], 0.0);
}

TEST(RunsTable, ViolationAndTrackingPerRun) {
  auto runs = step_ramp_runs();
  runs[2].emissions.soot_violation_s = 12.5;
  kpi::TrackingKpi p;
  p.rms = 1.5, p.max_abs = 4, p.steady_rms = 0.25, p.steady_mean = -0.1, p.steady_time_s = 40;
  runs[2].p_im_kPa = p;
  kpi::TrackingKpi c = p;
  c.rms = 0.8;
  runs[2].chi_egr_pct = c;
  runs[2].drive = kpi::DriveKpi{42.5, 3.25, 60};
  std::reverse(runs.begin(), runs.end());  // the tables sort by scenario, then tuning
  const csv::Table back = round_trip(runs_csv(runs));
  ASSERT_EQ(back.rows(), 5u);
  EXPECT_EQ(back.column("tuning"), (std::vector<double>{0, 1, 2, 3, 4}));
  EXPECT_EQ(back.column("soot_violation")[2], 12.5);
  EXPECT_EQ(back.column("p_im_rms")[2], 1.5);
  EXPECT_EQ(back.unit("p_im_rms"), "kPa");
  EXPECT_EQ(back.column("p_im_steady_mean")[2], -0.1);
  EXPECT_EQ(back.column("chi_egr_rms")[2], 0.8);
  EXPECT_EQ(back.unit("chi_egr_rms"), "%");
  EXPECT_TRUE(std::isnan(back.column("p_im_rms")[0]));
  EXPECT_EQ(back.column("torque_deficit_rms_Nm")[2], 42.5);  // the names the sweep reads
  EXPECT_EQ(back.unit("torque_deficit_rms_Nm"), "N.m");
  EXPECT_EQ(back.column("smoke_limiter_active_s")[2], 3.25);
  EXPECT_TRUE(std::isnan(back.column("smoke_limiter_active_s")[0]));
  const auto rows = md_rows(runs_markdown(runs));
  ASSERT_EQ(rows.size(), 2u + 5);
  for (const auto& r : rows) EXPECT_EQ(r.size(), 18u);
  EXPECT_EQ(rows[4][16], "42.50");
  EXPECT_EQ(rows[2][17], "-");
  EXPECT_EQ(rows[4][1], "EMPC-B");
  EXPECT_EQ(rows[4][7], "12.50");
  EXPECT_EQ(rows[4][8], "1.500");
  EXPECT_EQ(rows[2][8], "-");
}

TEST(PhysicsTable, SecondOpinionDirections) {
  auto runs = step_ramp_runs();
  EXPECT_THROW(physics_markdown(runs), StudyError);
  runs[0].physics = emis(500, 400, 1.0, 2.0);
  runs[2].physics = emis(450, 500, 1.5, 1.0);  // B: -10 % (NN +10 %), +25 % (NN -10 %), +50 %, -50 %
  const csv::Table back = round_trip(physics_csv(runs));
  ASSERT_EQ(back.rows(), 2u);
  EXPECT_NEAR(back.column("cumulative_NOx_change")[1], -10.0, 1e-12);
  EXPECT_EQ(back.column("cumulative_NOx_as_NN")[1], 0.0);
  EXPECT_EQ(back.column("peak_NOx_as_NN")[1], 0.0);
  EXPECT_EQ(back.column("average_soot_as_NN")[1], 1.0);
  EXPECT_EQ(back.column("peak_soot_as_NN")[1], 1.0);
  EXPECT_TRUE(std::isnan(back.column("peak_soot_as_NN")[0]));
  const auto rows = md_rows(physics_markdown(runs));
  ASSERT_EQ(rows.size(), 4u);
  for (const auto& r : rows) EXPECT_EQ(r.size(), 2u + 4 * 3);
  runs[0].physics.reset();
  EXPECT_THROW(physics_csv(runs), StudyError);  // B has physics, its baseline has none
}

TEST(Files, WriteTablesWritesEveryFileReadableBack) {
  std::vector<RunResult> runs = step_ramp_runs();
  runs.push_back(run(Scenario::Whtc, Tuning::Baseline, emis(3000, 1000, 3, 8)));
  runs.push_back(run(Scenario::Whtc, Tuning::D, emis(2500, 900, 2.8, 5)));
  const fs::path dir = fs::temp_directory_path() / ("dmpc_study_files_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const auto files = write_tables(dir, runs);
  std::vector<std::string> names;
  for (const auto& f : files) names.push_back(f.filename().string());
  EXPECT_EQ(names, (std::vector<std::string>{"tables.md", "table2.csv", "table3.csv", "table4.csv", "table5.csv",
                                             "runs.csv", "targets.csv"}));
  const csv::Table t5 = csv::read_csv(dir / "table5.csv");
  EXPECT_EQ(t5.rows(), 2u);  // baseline, D
  EXPECT_EQ(t5.cols(), 1u + 2 * 4);
  EXPECT_DOUBLE_EQ(t5.column("peak_soot_WHTC_paper")[1], -34.741);
  EXPECT_EQ(t5.column("peak_soot_WHTC_agrees")[1], 1.0);
  EXPECT_EQ(csv::read_csv(dir / "runs.csv").rows(), 7u);
  std::ifstream md(dir / "tables.md");
  const std::string text((std::istreambuf_iterator<char>(md)), std::istreambuf_iterator<char>());
  for (const char* caption : {"Table 2:", "Table 3:", "Table 4:", "Table 5:", "Per run", "Issue 12 item 5 targets"})
    EXPECT_NE(text.find(caption), std::string::npos) << caption;
  fs::remove_all(dir);
}
