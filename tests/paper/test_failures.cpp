// A failing run next to a good one: the failure is reported (component, time, the FMU's message), its
// rows are kept, the other run's results are written. And the command line's errors.
#include <gtest/gtest.h>
#include "dieselmpc/test_paths.hpp"

#include <fstream>

#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/paper/outputs.hpp"
#include "dieselmpc/paper/study_runner.hpp"
#include "paper_testkit.hpp"

using namespace dieselmpc;
using namespace paper_test;

namespace {

void copy_tunings(const fs::path& to) {
  fs::create_directories(to);
  for (const auto& e : fs::directory_iterator(fs::path(DMPC_TEST_SOURCE_DIR) / "resources/hierarchicalmpc"))
    if (e.path().extension() == ".ssv") fs::copy_file(e.path(), to / e.path().filename());
}

}  // namespace

TEST(PaperFailures, AFailingRunIsReportedAndTheOthersKept) {
  Scratch s;
  copy_tunings(s / "tunings");
  // EMPC-B with an EMPC sample time other than the LPV table's: the controller refuses to initialize.
  {
    std::string text = read_text(s / "tunings/empc_b.ssv");
    const std::string from = "name=\"Ts_empc\"><ssv:Real value=\"0.1\"";
    const auto i = text.find(from);
    ASSERT_NE(i, std::string::npos);
    text.replace(i, from.size(), "name=\"Ts_empc\"><ssv:Real value=\"0.125\"");
    std::ofstream(s / "tunings/empc_b.ssv", std::ios::binary) << text;
  }
  auto o = shipped_options(s / "out");
  o.tuning_dir = s / "tunings";
  o.scenarios = {study::Scenario::StepRamp};
  o.tunings = {study::Tuning::Baseline, study::Tuning::B};
  o.duration_s = 5;
  const paper::StudyPlan plan = paper::make_plan(o);
  const paper::StudyRun st = paper::run_study(plan, nullptr);
  ASSERT_EQ(st.runs.size(), 2u);
  const auto& base = st.runs[0];
  const auto& b = st.runs[1];
  ASSERT_EQ(b.tuning, study::Tuning::B);
  EXPECT_TRUE(base.ok) << base.error;
  EXPECT_FALSE(b.ok);
  EXPECT_NE(b.error.find("component 'mpc'"), std::string::npos) << b.error;
  EXPECT_NE(b.error.find("0.125"), std::string::npos) << b.error;  // the FMU's own words on the bad value
  EXPECT_NE(b.error.find("fmi2EnterInitializationMode"), std::string::npos) << b.error;
  EXPECT_FALSE(b.result.has_value());
  EXPECT_EQ(b.rows, 0u);  // refused at initialization: nothing computed (mid-run failures: below)

  const paper::Outputs out = paper::write_outputs(plan, st);
  const csv::Table sum = csv::read_csv(o.out_dir / "summary.csv");
  ASSERT_EQ(sum.rows(), 2u);
  EXPECT_EQ(sum.column("ok")[0], 1.0);
  EXPECT_EQ(sum.column("ok")[1], 0.0);
  const std::string summary = read_text(o.out_dir / "summary.md");
  EXPECT_NE(summary.find("**Failed runs**"), std::string::npos);
  EXPECT_NE(summary.find("0.125"), std::string::npos);
  // The baseline's own results are written.
  const csv::Table runs = csv::read_csv(o.out_dir / "runs.csv");
  ASSERT_EQ(runs.rows(), 1u);
  EXPECT_EQ(runs.column("tuning")[0], 0.0);
  EXPECT_TRUE(fs::exists(o.out_dir / "figures/airpath_step_ramp_baseline.png"));
  EXPECT_TRUE(fs::exists(o.out_dir / "report.md"));
}

TEST(PaperFailures, CommandLineErrors) {
  std::string out;
  EXPECT_EQ(run_cli("paper --help", out), 0);
  EXPECT_NE(out.find("--duration"), std::string::npos);
  EXPECT_EQ(run_cli("paper --tunings baseline,empc_x", out), 2);
  EXPECT_NE(out.find("unknown tuning 'empc_x'"), std::string::npos) << out;
  EXPECT_EQ(run_cli("paper --duration -3", out), 2);
  EXPECT_NE(out.find("--duration"), std::string::npos) << out;
  EXPECT_EQ(run_cli("paper --bogus", out), 2);
  Scratch s;
  EXPECT_EQ(run_cli("paper --out " + (s / "o").string() + " --tuning-dir " + (s / "none").string(), out), 1);
  EXPECT_NE(out.find("no parameter file"), std::string::npos) << out;
}

TEST(PaperFailures, CommandLineShortStudy) {
  Scratch s;
  std::string out;
  const int st = run_cli("paper --quiet --scenarios step_ramp --tunings baseline,empc_a --duration 2 --no-figures --out " +
                             (s / "o").string(),
                         out);
  EXPECT_EQ(st, 0) << out;
  EXPECT_NE(out.find("Table 2"), std::string::npos) << out;  // the tables are printed
  EXPECT_NE(out.find("real-time factor"), std::string::npos) << out;
  EXPECT_TRUE(fs::exists(s / "o/table2.csv"));
  EXPECT_FALSE(fs::exists(s / "o/figures/airpath_step_ramp_baseline.png"));
  // Without the baseline there are no % changes: the per-run KPIs are written, Tables 2-5 are not, and
  // that is a note (asked for), not a failure.
  EXPECT_EQ(run_cli("paper --quiet --scenarios step_ramp --tunings empc_b --duration 2 --no-figures --out " + (s / "n").string(), out), 0)
      << out;
  EXPECT_NE(out.find("note: step/ramp EMPC-B: not in Tables 2-5"), std::string::npos) << out;
  EXPECT_EQ(csv::read_csv(s / "n/runs.csv").rows(), 1u);
  EXPECT_FALSE(fs::exists(s / "n/table2.csv"));
}

// simulate's KPI observer computes with master/kpi; --kpi-from skips a warm-up.
TEST(PaperFailures, SimulateKpiFromSkipsTheWarmup) {
  const fs::path fx = DMPC_TEST_FIXTURE_FMU_DIR;
  Scratch s;
  std::string out;
  ASSERT_EQ(run_cli("simulate " + (fx / "gain_integrator.ssd").string() + " --input " + (fx / "ramp.csv").string() +
                        " --output " + (s / "r.csv").string() + " --kpi v --kpi-from 0.5 --quiet",
                    out),
            0)
      << out;
  // v = t on [0.5, 1]: integral (1 - 0.25) / 2 = 0.375, mean 0.75, min 0.5 at 0.5 s.
  EXPECT_NE(out.find("v [m/s]: integral 0.375 m/s.s, mean 0.75, min 0.5 at 0.5 s, max 1 at 1 s"), std::string::npos) << out;
}

// A run that fails in the middle (a component of the system refuses a doStep at t = 60 s): the WHTC runs
// fail there and keep their 60 s of rows; the step/ramp runs, which end before, have their results.
TEST(PaperFailures, AMidRunFailureKeepsItsRows) {
  Scratch s;
  std::string ssd = read_text(fs::path(DMPC_TEST_SOURCE_DIR) / "resources/systems/closed_loop.ssd");
  const std::string anchor = "    </ssd:Elements>";
  const auto i = ssd.find(anchor);
  ASSERT_NE(i, std::string::npos);
  ssd.insert(i, "      <ssd:Component name=\"failer\" source=\"Failer.fmu\" type=\"application/x-fmu-sharedlibrary\">\n"
                "        <ssd:ParameterBindings><ssd:ParameterBinding source=\"failer.ssv\"/></ssd:ParameterBindings>\n"
                "      </ssd:Component>\n");
  const std::string rel = "source=\"../hierarchicalmpc/baseline.ssv\"";
  const auto b = ssd.find(rel);
  ASSERT_NE(b, std::string::npos);
  ssd.replace(b, rel.size(), "source=\"" + (fs::path(DMPC_TEST_SOURCE_DIR) / "resources/hierarchicalmpc/baseline.ssv").string() + "\"");
  std::ofstream(s / "loop.ssd", std::ios::binary) << ssd;
  std::ofstream(s / "failer.ssv", std::ios::binary)
      << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<ssv:ParameterSet version=\"1.0\" name=\"failer\" "
         "xmlns:ssv=\"http://ssp-standard.org/SSP1/SystemStructureParameterValues\"><ssv:Parameters>"
         "<ssv:Parameter name=\"fail_time\"><ssv:Real value=\"60.01\"/></ssv:Parameter></ssv:Parameters></ssv:ParameterSet>\n";
  fs::copy_file(fs::path(DMPC_TEST_FIXTURE_FMU_DIR) / "Failer.fmu", s / "Failer.fmu");  // next to the .ssd, not in --fmu-dir

  auto o = shipped_options(s / "out");
  o.system_file = s / "loop.ssd";
  o.scenarios = {study::Scenario::StepRamp, study::Scenario::Whtc};
  o.tunings = {study::Tuning::Baseline, study::Tuning::B};
  o.duration_s = 20;  // step/ramp ends at 50 s, the WHTC would at 120 s
  const paper::StudyPlan plan = paper::make_plan(o);
  const paper::StudyRun st = paper::run_study(plan, nullptr);
  ASSERT_EQ(st.runs.size(), 4u);
  for (const auto& r : st.runs) {
    SCOPED_TRACE(r.csv.string());
    if (r.scenario == study::Scenario::StepRamp) {
      EXPECT_TRUE(r.ok) << r.error;
      continue;
    }
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.error.find("component 'failer'"), std::string::npos) << r.error;
    EXPECT_NE(r.error.find("t = 60"), std::string::npos) << r.error;
    const csv::Table t = csv::read_csv(r.csv);
    EXPECT_EQ(t.rows(), r.rows);
    EXPECT_EQ(t.rows(), 1201u);  // 0 ... 60 s at 0.05 s, flushed when the run failed
  }
  const paper::Outputs out = paper::write_outputs(plan, st);
  const csv::Table t2 = csv::read_csv(o.out_dir / "table2.csv");
  EXPECT_EQ(t2.rows(), 2u);                          // the step/ramp table is complete
  EXPECT_FALSE(fs::exists(o.out_dir / "table4.csv"));  // no cycle run finished
  EXPECT_NE(read_text(o.out_dir / "report.md").find("**Failed runs**"), std::string::npos);
}
