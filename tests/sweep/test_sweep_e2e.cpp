// A small sweep end to end through the CLI on the threads engine: the runs' KPIs are those of
// `dieselmpc paper` for the same tuning (the same in-process path), a rerun runs nothing, damaged and
// missing results are rerun and give the same merged CSV bit for bit, a failing run is reported with its
// error and does not block the others, and a folder of another spec is refused.
#include <gtest/gtest.h>
#include "dieselmpc/test_paths.hpp"

#include "dieselmpc/test_support/command.hpp"
#include "dieselmpc/test_support/in_process_units.hpp"
#include "dieselmpc/test_support/scratch.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/sweep/results.hpp"

namespace fs = std::filesystem;
using namespace dieselmpc;

namespace {

using test_support::read_text;

// A scratch folder of this file's tests.
struct Scratch : test_support::Scratch {
  Scratch() : test_support::Scratch("dmpc_sweep_e2e") {}
};

// The sweeps, not the FMU binaries: the product FMUs run linked into this binary (no unpacking and dlopen per run);
// sweep.slurm_job_array runs the `dieselmpc` executable on the real archives.
const test_support::UnitsInProcess kUnitsInProcess;

// `dieselmpc <args>` (words separated by spaces) run in this process: its exit status; its stdout, then its
// stderr, in out.
int run_cli(const std::string& args, std::string& out) {
  std::vector<std::string> words;
  std::istringstream in(args);
  for (std::string w; in >> w;) words.push_back(w);
  testing::internal::CaptureStdout();
  testing::internal::CaptureStderr();
  const int status = test_support::run_dieselmpc(words);
  out = testing::internal::GetCapturedStdout();
  out += testing::internal::GetCapturedStderr();
  return status;
}

const std::string kRes = std::string(DMPC_TEST_SOURCE_DIR) + "/resources";

void write_spec(const fs::path& f, const std::string& params, const std::string& extra = "") {
  std::ofstream(f) << "dieselmpc-sweep 1\n"
                   << "system = " << kRes << "/systems/closed_loop.ssd\n"
                   << "tuning = " << kRes << "/hierarchicalmpc/empc_c.ssv\n"
                   << "scenarios = step_ramp\nduration_s = 8\n"
                   << params << extra;
}

std::vector<std::string> lines(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);)
    if (!l.empty()) out.push_back(l);
  return out;
}

}  // namespace

TEST(SweepThreads, RunsResumesAndMatchesThePaperPath) {
  Scratch s;
  const fs::path spec = s.path() / "small.sweep", dir = s.path() / "out";
  write_spec(spec, "param mpc.eta = list 0.001 0.01\nparam mpc.zeta = list 10 100\n", "references = baseline, empc_b\n");
  const std::string run = "sweep " + spec.string() + " --out " + dir.string() + " --jobs 2 --fmu-dir " + DMPC_TEST_FMU_DIR;
  std::string out;
  ASSERT_EQ(run_cli(run, out), 0) << out;
  ASSERT_EQ(run_cli("sweep collect " + dir.string(), out), 0) << out;
  const std::string merged = read_text(dir / "sweep.csv");
  const auto rows = lines(merged);
  ASSERT_EQ(rows.size(), 2u + 6u) << merged;  // comment, header, 4 sweep points + 2 references
  EXPECT_EQ(rows[1].rfind("id,scenario,tuning,seed,point,mpc.eta,mpc.zeta,status,cumulative_NOx_ppm_s,", 0), 0u) << rows[1];
  // No time series left behind (keep_series is off).
  EXPECT_TRUE(!fs::exists(dir / "series") || fs::is_empty(dir / "series"));

  // The reference EMPC-B is the paper step's run of EMPC-B: the same KPIs, bit for bit.
  const fs::path paper_out = s.path() / "paper";
  ASSERT_EQ(run_cli("paper --scenarios step_ramp --tunings baseline,empc_b --duration 8 --no-figures --quiet --fmu-dir " +
                    std::string(DMPC_TEST_FMU_DIR) + " --out " + paper_out.string(),
                out),
            0)
      << out;
  const csv::Table runs = csv::read_csv(paper_out / "runs.csv");
  std::string why;
  const auto b = sweep::read_result(sweep::result_file(dir, "step_ramp-empc_b"), why);
  ASSERT_TRUE(b) << why;
  std::size_t row = runs.rows();
  for (std::size_t i = 0; i < runs.rows(); ++i)
    if (runs.column("tuning")[i] == 2) row = i;  // EMPC-B's code
  ASSERT_LT(row, runs.rows());
  auto kpi = [&](const std::string& n) -> double {
    for (const auto& k : b->kpis)
      if (k.name == n) return k.value;
    return NAN;
  };
  EXPECT_EQ(kpi("cumulative_NOx_ppm_s"), runs.column("cumulative_NOx")[row]);
  EXPECT_EQ(kpi("average_soot_pct"), runs.column("average_soot")[row]);
  EXPECT_EQ(kpi("peak_NOx_ppm"), runs.column("peak_NOx")[row]);
  EXPECT_EQ(kpi("p_im_rms_kPa"), runs.column("p_im_rms")[row]);
  // The drive KPIs reach the sweep too (the torque constraint of collect uses the first).
  EXPECT_EQ(kpi("torque_deficit_rms_Nm"), runs.column("torque_deficit_rms_Nm")[row]);
  EXPECT_EQ(kpi("smoke_limiter_active_s"), runs.column("smoke_limiter_active_s")[row]);
  EXPECT_GT(kpi("torque_deficit_rms_Nm"), 0.0);

  // A rerun runs nothing and leaves the results alone.
  const auto some = sweep::result_file(dir, "step_ramp-baseline");
  const auto stamp = fs::last_write_time(some);
  ASSERT_EQ(run_cli(run, out), 0) << out;
  EXPECT_NE(out.find("every run is done"), std::string::npos) << out;
  EXPECT_EQ(fs::last_write_time(some), stamp);

  // One result truncated, one deleted: exactly those two run again, and the merged CSV is the same.
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir / "results")) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  ASSERT_EQ(files.size(), 6u);
  const std::string text = read_text(files[1]);
  std::ofstream(files[1], std::ios::binary | std::ios::trunc) << text.substr(0, text.size() - 30);
  fs::remove(files[3]);
  ASSERT_EQ(run_cli(run + " --dry-run", out), 1) << out;
  const auto listed = lines(out);
  std::vector<std::string> ids;
  for (const auto& l : listed)
    if (l.rfind("step_ramp-", 0) == 0) ids.push_back(l);
  std::sort(ids.begin(), ids.end());
  EXPECT_EQ(ids, (std::vector<std::string>{files[1].stem().string(), files[3].stem().string()})) << out;
  EXPECT_NE(out.find("not whole"), std::string::npos) << out;
  ASSERT_EQ(run_cli(run, out), 0) << out;
  EXPECT_NE(out.find("2 ok, 0 failed"), std::string::npos) << out;
  ASSERT_EQ(run_cli("sweep collect " + dir.string(), out), 0) << out;
  EXPECT_EQ(read_text(dir / "sweep.csv"), merged);

  // Another spec into the same folder is refused, naming why; the results stay.
  write_spec(spec, "param mpc.eta = list 0.001 0.02\nparam mpc.zeta = list 10 100\n", "references = baseline, empc_b\n");
  EXPECT_EQ(run_cli(run, out), 1) << out;
  EXPECT_NE(out.find("holds the sweep of another spec"), std::string::npos) << out;
  EXPECT_EQ(std::distance(fs::directory_iterator(dir / "results"), fs::directory_iterator{}), 6);
}

TEST(SweepThreads, AFailingRunIsReportedAndDoesNotBlockTheOthers) {
  Scratch s;
  const fs::path spec = s.path() / "fail.sweep", dir = s.path() / "out";
  // An EMPC sample time other than the LPV table's: the controller refuses it at initialization.
  write_spec(spec, "param mpc.Ts_empc = list 0.1 0.125\n");
  const std::string run = "sweep " + spec.string() + " --out " + dir.string() + " --jobs 2 --quiet --fmu-dir " + DMPC_TEST_FMU_DIR;
  std::string out;
  EXPECT_EQ(run_cli(run, out), 1) << out;
  EXPECT_NE(out.find("1 ok, 1 failed"), std::string::npos) << out;
  EXPECT_NE(out.find("0.125"), std::string::npos) << out;
  EXPECT_EQ(run_cli("sweep collect " + dir.string() + " --no-figures", out), 1) << out;
  EXPECT_NE(out.find("1 of 2 runs done, 1 failed"), std::string::npos) << out;
  EXPECT_NE(out.find("failed: "), std::string::npos) << out;
  // A rerun tries the failed run again, and only that one.
  EXPECT_EQ(run_cli(run + " --dry-run", out), 1) << out;
  EXPECT_NE(out.find("failed before, rerun"), std::string::npos) << out;
  std::size_t listed = 0;
  for (const auto& l : lines(out)) listed += l.rfind("step_ramp-sweep-", 0) == 0;
  EXPECT_EQ(listed, 1u) << out;
}

TEST(SweepThreads, PlantVariationThroughAFileValuedParameter) {
  Scratch s;
  // The shipped engine parameters as they are, and with a 20 K hotter ambient and intake.
  const fs::path nominal = s.path() / "nominal.txt", hot = s.path() / "hot.txt";
  const std::string text = read_text(fs::path(kRes) / "dieselairpath/engine_parameters.txt");
  std::ofstream(nominal, std::ios::binary) << text;
  std::string warm = text;
  for (const std::string key : {"T_amb       298.4636", "T_im        300.6186"}) {
    const auto i = warm.find(key);
    ASSERT_NE(i, std::string::npos) << key;
    warm.replace(i, key.size(), key.substr(0, 12) + (key[2] == 'a' ? "318.4636" : "320.6186"));
  }
  std::ofstream(hot, std::ios::binary) << warm;
  const fs::path spec = s.path() / "plants.sweep", dir = s.path() / "out";
  write_spec(spec, "param plant.parameter_file = files nominal.txt hot.txt\n", "references = empc_c\n");
  std::string out;
  ASSERT_EQ(run_cli("sweep " + spec.string() + " --out " + dir.string() + " --jobs 2 --quiet --fmu-dir " + DMPC_TEST_FMU_DIR, out), 0) << out;
  ASSERT_EQ(run_cli("sweep collect " + dir.string() + " --no-figures", out), 0) << out;
  // Rows: nominal, hot, the reference EMPC-C (the base tuning on the packed parameter file).
  const auto rows = lines(read_text(dir / "sweep.csv"));
  ASSERT_EQ(rows.size(), 5u);
  auto kpis = [](const std::string& row) { return row.substr(row.find(",ok,")); };
  EXPECT_NE(rows[2].find(nominal.string()), std::string::npos) << rows[2];
  EXPECT_EQ(kpis(rows[2]), kpis(rows[4]));  // the same engine, whether from the packed file or a copy
  EXPECT_NE(kpis(rows[3]), kpis(rows[2]));  // a hotter engine is another engine
}

TEST(SweepThreads, SpecErrorsAreReportedBeforeAnythingRuns) {
  Scratch s;
  const fs::path spec = s.path() / "bad.sweep";
  std::string out;
  write_spec(spec, "param mpc.no_such_weight = list 1 2\n");
  EXPECT_EQ(run_cli("sweep " + spec.string() + " --out " + (s.path() / "o").string() + " --fmu-dir " + DMPC_TEST_FMU_DIR, out), 1) << out;
  EXPECT_NE(out.find("bad.sweep:6: parameter 'mpc.no_such_weight'"), std::string::npos) << out;
  write_spec(spec, "param mpc.eta = list 1 2\n", "outputs = cumulative_NOx_ppm_s, nox_total\n");
  EXPECT_EQ(run_cli("sweep " + spec.string() + " --out " + (s.path() / "o").string() + " --fmu-dir " + DMPC_TEST_FMU_DIR, out), 1) << out;
  EXPECT_NE(out.find("outputs: unknown KPI 'nox_total'"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(s.path() / "o" / "results"));
  EXPECT_EQ(run_cli("sweep " + spec.string() + " --engine cloud", out), 2) << out;
}
