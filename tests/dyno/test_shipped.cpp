// The shipped datasets (resources/dyno/: the steady state from `dieselmpc dyno --truth --points 3672 ...`, the
// transient set from `dieselmpc dyno --only transient --truth --duration 3000`, docs/dyno.md: issue 12's denser
// steady-state design and longer program with coupled load steps; the design's first site
// and the program's start do not depend on the point count or the duration, so the defaults rerun them) are what
// the pipeline makes: the first site of the steady-state set and the first 20 s of the transient set are run again
// here (each site and the start of the program depend on nothing after them) and must equal the files to
// their printed digits.
#include <gtest/gtest.h>
#include "dieselmpc/test_paths.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <filesystem>

#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/dyno/dataset.hpp"
#include "dieselmpc/dyno/procedures.hpp"
#include "dyno_test_support.hpp"

using namespace dieselmpc::dyno;
namespace csv = dieselmpc::csv;

namespace {
const std::filesystem::path kShipped = DMPC_TEST_RESOURCES_DIR "/dyno";

void expect_same(double file, double now, const std::string& what, double rel_tol = 2e-7) {
  EXPECT_NEAR(file, now, rel_tol * std::max(1.0, std::fabs(now))) << what;  // 8 significant digits written
}

// The transient set is a simulation: 8 digits when it was made by this plant build (regenerated for issue 12
// on the plant with the exact actuator solution, so the 1e-4 allowance for the older plant is gone).
constexpr double kTransientRelTol = 2e-7;

// --duration 600 --closed-loop 900 (session 12): the open-loop program's 6001 rows, then five closed-loop
// segments of 9001 rows, one per tuning (docs/dyno.md, "Measured").
constexpr std::size_t kTransientRows = 6001 + 5 * 9001;

Envelope shipped_envelope() {
  return std::filesystem::exists(std::filesystem::path(DMPC_TEST_RESOURCES_DIR "/calibration") / "baseline_calibration.csv")
             ? calibration_envelope(DMPC_TEST_RESOURCES_DIR "/calibration")
             : provisional_envelope();
}
}  // namespace

TEST(DynoShipped, FirstSiteOfTheSteadyStateSetReproduces) {
  if (!std::filesystem::exists(kShipped / "steady_state.csv")) GTEST_SKIP() << "no shipped dataset";
  const csv::Table file = csv::read_csv(kShipped / "steady_state.csv");
  ASSERT_EQ(file.rows(), 3672u);  // --points 3672
  SteadyDesignOptions dopt;
  dopt.points = 3672;  // as shipped
  auto design = steady_state_design(shipped_envelope(), dopt);
  std::vector<SteadyPoint> site1;
  for (const auto& p : design)
    if (p.site == 1) site1.push_back(p);
  const SensorSettings sensors;
  SteadyStateSettings s;  // the defaults of the command
  const SteadyOutcome out = run_steady_state(dyno_test::cell(), site1, sensors, s, 1);
  ASSERT_TRUE(out.failures.empty());
  const auto cols = export_columns(sensors);
  for (std::size_t i = 0; i < out.results.size(); ++i) {
    EXPECT_EQ(file.column("point")[i], static_cast<double>(out.results[i].point.index));
    for (const auto& c : cols) expect_same(file.column(c.name)[i], out.results[i].mean[c.reading], c.name);
    expect_same(file.column("t_settle")[i], out.results[i].settle_s, "t_settle");
  }
}

TEST(DynoShipped, FirstTwentySecondsOfTheTransientSetReproduce) {
  if (!std::filesystem::exists(kShipped / "transient.csv")) GTEST_SKIP() << "no shipped dataset";
  const csv::Table file = csv::read_csv(kShipped / "transient.csv");
  ASSERT_EQ(file.rows(), kTransientRows);
  TransientOptions o;  // defaults but the duration (1200 s, seed 1): the first 20 s are the same program
  const TransientProgram prog(shipped_envelope(), o);
  const SensorSettings sensors;
  TransientSettings ts;
  ts.stop_s = 20;
  const auto cols = export_columns(sensors);
  std::size_t row = 0;
  run_transient(dyno_test::cell(), prog, sensors, ts, 1, [&](const TransientSample& x) {
    expect_same(file.column("time")[row], x.t_s, "time");
    for (const auto& c : cols)
      expect_same(file.column(c.name)[row], x.reading.measured[c.reading], c.name, kTransientRelTol);
    ++row;
  });
  EXPECT_EQ(row, 201u);
}

// The point of the moves: at (nearly) every site the shipped set shows the actuator sensitivities the
// EMPC exploits. EGR rate rises and NOx falls along the three EGR levels; p_im falls as the VGT opens.
// Exceptions, by the physics, not by site number: at and near full load (fuel >= 230 mg) p_im reaches or
// passes p_em, so little or no EGR can flow; at motoring and the lowest fuel (<= 5 mg) NOx (10-47 ppm) is at the
// analyser's noise. Every site between those shows the EGR ordering (356 of the 408 sites of --points 3672).
TEST(DynoShipped, EverySiteHoldsTheActuatorSensitivities) {
  if (!std::filesystem::exists(kShipped / "steady_state.csv")) GTEST_SKIP() << "no shipped dataset";
  const csv::Table t = csv::read_csv(kShipped / "steady_state.csv");
  std::map<int, std::map<int, std::size_t>> sites;  // site -> move -> row
  for (std::size_t r = 0; r < t.rows(); ++r)
    sites[static_cast<int>(t.column("site")[r])][static_cast<int>(t.column("move")[r])] = r;
  ASSERT_EQ(sites.size(), 408u);
  int egr_ok = 0, egr_sites = 0, vgt_ok = 0;
  auto sorted_by = [&](std::vector<std::size_t> rows, const char* key) {
    std::sort(rows.begin(), rows.end(), [&](std::size_t a, std::size_t b) { return t.column(key)[a] < t.column(key)[b]; });
    return rows;
  };
  for (auto& [site, m] : sites) {
    ASSERT_EQ(m.size(), 9u) << "site " << site;
    const auto e = sorted_by({m[0], m[1], m[2]}, "u_egr");
    const auto v = sorted_by({m[0], m[3], m[4]}, "u_vgt");
    const auto& chi = t.column("chi_egr");
    const auto& nox = t.column("NOx");
    const auto& pim = t.column("p_im");
    const double fuel_mg = t.column("w_inj")[m[0]];
    if (fuel_mg > 5 && fuel_mg < 230) {
      ++egr_sites;
      const bool ordered = chi[e[0]] < chi[e[1]] && chi[e[1]] < chi[e[2]] && nox[e[0]] > nox[e[1]] && nox[e[1]] > nox[e[2]];
      egr_ok += ordered;
      EXPECT_TRUE(ordered) << "site " << site << " (" << fuel_mg << " mg): EGR rate or NOx not ordered along the EGR levels";
    }
    vgt_ok += pim[v[0]] > pim[v[1]] && pim[v[1]] > pim[v[2]];
  }
  EXPECT_GE(egr_sites, 300);
  EXPECT_EQ(egr_ok, egr_sites);
  EXPECT_EQ(vgt_ok, 408);
}
