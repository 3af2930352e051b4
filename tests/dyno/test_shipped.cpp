// The shipped datasets (resources/dyno/, from `dieselmpc dyno` with the defaults) are what the pipeline
// makes: the first site of the steady-state set and the first 20 s of the transient set are run again
// here (each site and the start of the program depend on nothing after them) and must equal the files to
// their printed digits.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "common/csv_table.hpp"
#include "dyno/dataset.hpp"
#include "dyno/procedures.hpp"
#include "dyno_test_support.hpp"

using namespace dieselmpc::dyno;
namespace csv = dieselmpc::csv;

namespace {
const std::filesystem::path kShipped = DYNO_TEST_SHIPPED_DIR;

void expect_same(double file, double now, const std::string& what) {
  EXPECT_NEAR(file, now, 2e-7 * std::max(1.0, std::fabs(now))) << what;  // 8 significant digits written
}

Envelope shipped_envelope() {
  return have_calibration_library() && std::filesystem::exists(std::filesystem::path(DYNO_TEST_CALIBRATION_DIR) /
                                                               "baseline_calibration.csv")
             ? calibration_envelope(DYNO_TEST_CALIBRATION_DIR)
             : provisional_envelope();
}
}  // namespace

TEST(DynoShipped, FirstSiteOfTheSteadyStateSetReproduces) {
  if (!std::filesystem::exists(kShipped / "steady_state.csv")) GTEST_SKIP() << "no shipped dataset";
  const csv::Table file = csv::read_csv(kShipped / "steady_state.csv");
  ASSERT_EQ(file.rows(), 306u);
  auto design = steady_state_design(shipped_envelope(), SteadyDesignOptions{});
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
  ASSERT_EQ(file.rows(), 12001u);
  TransientOptions o;  // defaults: 1200 s, seed 1
  const TransientProgram prog(shipped_envelope(), o);
  const SensorSettings sensors;
  TransientSettings ts;
  ts.stop_s = 20;
  const auto cols = export_columns(sensors);
  std::size_t row = 0;
  run_transient(dyno_test::cell(), prog, sensors, ts, 1, [&](const TransientSample& x) {
    expect_same(file.column("time")[row], x.t_s, "time");
    for (const auto& c : cols) expect_same(file.column(c.name)[row], x.reading.measured[c.reading], c.name);
    ++row;
  });
  EXPECT_EQ(row, 201u);
}
