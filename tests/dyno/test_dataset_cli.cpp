// `dieselmpc dyno` as a user runs it, on a reduced design: the files' header, column names and units
// (against the FMUs' own declarations), row counts, the truth files, exit statuses, a failing point.
#include <gtest/gtest.h>

#include <string>

#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/dyno/dataset.hpp"
#include "dieselmpc/test_paths.hpp"
#include "dieselmpc/test_support/shell.hpp"
#include "dyno_test_support.hpp"

namespace csv = dieselmpc::csv;
using namespace dieselmpc::dyno;

namespace {
int run(const std::string& args, std::string& output) {
  return dieselmpc::test_support::run_shell(std::string(DMPC_TEST_CLI) + " dyno " + args, output);
}

const std::string kQuick =
    " --system " DMPC_TEST_RESOURCES_DIR "/dyno/test_cell.ssd --fmu-dir " DMPC_TEST_FMU_DIR
    " --provisional-baseline --ramp 1 --settle-min 3 --settle-max 60 --average 2 --quiet";

// The documented columns (docs/dyno.md), in file order.
const std::vector<std::string> kColumns{"p_rail", "soi_main", "q_main", "q_pilot", "M_e", "N_e", "p_im", "p_em",
                                        "maf", "u_egr", "u_vgt", "NOx", "soot", "w_inj", "chi_egr", "soot_mg_m3"};
const std::vector<std::string> kUnits{"MPa", "deg", "mm3/stroke", "mm3/stroke", "N.m", "rpm", "kPa", "kPa",
                                      "g/s", "%", "%", "ppm", "%", "mg/stroke", "%", "mg/m3"};
}  // namespace

TEST(DynoCli, HelpAndUsageErrors) {
  std::string out;
  EXPECT_EQ(run("--help", out), 0);
  EXPECT_NE(out.find("--points N"), std::string::npos) << out;
  EXPECT_NE(out.find("--duration S"), std::string::npos);
  EXPECT_NE(out.find("--seed N"), std::string::npos);
  EXPECT_NE(out.find("[resources/dyno]"), std::string::npos);
  EXPECT_EQ(run("--bogus", out), 2) << out;
  EXPECT_EQ(run("--points 0", out), 2) << out;
  EXPECT_EQ(run("--only both", out), 2) << out;
  EXPECT_EQ(run("--coupled-steps 1.5", out), 2) << out;
  EXPECT_NE(out.find("--coupled-steps must be a share in [0, 1]"), std::string::npos) << out;
  EXPECT_EQ(run("--coupled-steps -0.1", out), 2) << out;
  EXPECT_EQ(run("--closed-loop-speeds 1500", out), 2) << out;
  EXPECT_NE(out.find("--closed-loop-speeds 1500: expected LO:HI in rpm"), std::string::npos) << out;
  EXPECT_EQ(run("--closed-loop-speeds 2000:1200", out), 2) << out;
  EXPECT_NE(out.find("expected 0 < LO < HI"), std::string::npos) << out;
  EXPECT_EQ(run("--closed-loop-idle 1.5", out), 2) << out;
  EXPECT_NE(out.find("--closed-loop-idle must be a share in [0, 1]"), std::string::npos) << out;
  // A band narrower than a speed ramp needs, inside the envelope, is refused before anything runs.
  dyno_test::Scratch tmp;
  EXPECT_EQ(run("--out " + tmp.path().string() + " --only transient --duration 1 --closed-loop 1 --closed-loop-speeds 1800:2500" +
                    kQuick,
                out),
            2)
      << out;
  EXPECT_NE(out.find("--closed-loop-speeds: transient program: the speed band 1800-"), std::string::npos) << out;
}

TEST(DynoCli, ReducedRunWritesTheDocumentedColumnsUnitsAndHeader) {
  dyno_test::Scratch tmp;
  std::string out;
  ASSERT_EQ(run("--out " + tmp.path().string() + " --points 3 --duration 3 --seed 9 --truth" + kQuick, out), 0) << out;

  const csv::Table ss = csv::read_csv(tmp.path() / "steady_state.csv");
  const csv::Table ts = csv::read_csv(tmp.path() / "transient.csv");
  ASSERT_EQ(ss.rows(), 3u);
  ASSERT_EQ(ts.rows(), 31u);
  EXPECT_EQ(ss.names.front(), "point");
  EXPECT_EQ(ts.names.front(), "time");
  EXPECT_EQ(ts.units.front(), "s");
  for (std::size_t i = 0; i < kColumns.size(); ++i) {
    EXPECT_EQ(ss.names.at(i + 1), kColumns[i]);
    EXPECT_EQ(ss.units.at(i + 1), kUnits[i]) << kColumns[i];
    EXPECT_EQ(ts.names.at(i + 1), kColumns[i]);
    EXPECT_EQ(ts.units.at(i + 1), kUnits[i]) << kColumns[i];
  }
  for (const char* extra : {"NOx_sd", "soot_sd", "t_settle", "stability", "site", "move"}) EXPECT_TRUE(ss.find(extra)) << extra;
  // Units are the FMUs' own declarations of the variables they are measured from.
  const auto& sys = dyno_test::cell().system();
  for (const auto& c : SensorSettings{}.channels) {
    const auto [comp, var] = sys.resolve(c.source);
    const auto& md = sys.components()[comp].fmu->model_description();
    EXPECT_EQ(md.effective_unit(*var), ts.unit(c.column)) << c.source;
  }
  {
    const auto [comp, var] = sys.resolve("cell.NOx");
    EXPECT_EQ(sys.components()[comp].fmu->model_description().effective_unit(*var), ts.unit("NOx"));
    const auto [comp2, var2] = sys.resolve("cell.soot");
    EXPECT_EQ(sys.components()[comp2].fmu->model_description().effective_unit(*var2), ts.unit("soot"));
  }
  // 10 Hz time base.
  for (std::size_t i = 0; i < ts.rows(); ++i) EXPECT_DOUBLE_EQ(ts.data[0][i], 0.1 * static_cast<double>(i));
  // Header: what, command, version, seed; every sensor's level.
  const std::string text = dyno_test::read_text(tmp.path() / "steady_state.csv");
  EXPECT_NE(text.find("# command: dieselmpc dyno --out"), std::string::npos);
  EXPECT_NE(text.find("# version: dieselmpc "), std::string::npos);
  EXPECT_NE(text.find("# seed: 9\n"), std::string::npos);
  EXPECT_NE(text.find("# sensor NOx [ppm]: heated-line CLD analyser (cell.NOx); delay 0.2 s, lag 0.35 s"),
            std::string::npos);
  EXPECT_NE(dyno_test::read_text(tmp.path() / "transient.csv").find("# program: seeded random sequence"), std::string::npos);
  // Truth files: same layout; the steady-state truth is the noise-free mean, close to the measured one.
  const csv::Table sst = csv::read_csv(tmp.path() / "steady_state_truth.csv");
  const csv::Table tst = csv::read_csv(tmp.path() / "transient_truth.csv");
  ASSERT_EQ(sst.rows(), 3u);
  ASSERT_EQ(tst.rows(), 31u);
  for (std::size_t r = 0; r < 3; ++r) {
    EXPECT_NEAR(ss.column("p_im")[r], sst.column("p_im")[r], 0.2);
    EXPECT_NE(ss.column("NOx")[r], sst.column("NOx")[r]);
  }
  // Data in physical ranges.
  for (std::size_t r = 0; r < ts.rows(); ++r) {
    EXPECT_GT(ts.column("p_im")[r], 90);
    EXPECT_GE(ts.column("NOx")[r], 0);
    EXPECT_GE(ts.column("soot")[r], 0);
    EXPECT_LE(ts.column("soot")[r], 99.9);
  }
}

TEST(DynoCli, AFailingPointGivesExitStatusOneAndTheFileKeepsTheOthers) {
  dyno_test::Scratch tmp;
  const auto map = dyno_test::broken_fuel_map(tmp.path(), 1000);
  std::string out;
  // 36 points = 4 sites: the three low-speed sites at 600 rpm (motoring, idle, full load: SOI out of the
  // emissions unit's range) and the first Halton site, 1300 rpm (fine).
  const int st = run("--out " + tmp.path().string() + " --only steady --points 36 --param plant.fuel_map_file=" +
                         map.string() + kQuick, out);
  EXPECT_EQ(st, 1) << out;
  EXPECT_NE(out.find("27 of 36 steady-state points failed"), std::string::npos) << out;
  EXPECT_NE(out.find("point 1 (site 1, baseline: N_e 600 rpm"), std::string::npos) << out;
  const csv::Table ss = csv::read_csv(tmp.path() / "steady_state.csv");
  ASSERT_EQ(ss.rows(), 9u);
  EXPECT_EQ(ss.column("point").front(), 28.0);
  const std::string failures = dyno_test::read_text(tmp.path() / "steady_state_failures.txt");
  EXPECT_NE(failures.find("point 9 (site 1, EGR-VGT-"), std::string::npos) << failures;
  EXPECT_FALSE(std::filesystem::exists(tmp.path() / "transient.csv"));
}
