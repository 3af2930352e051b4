// The calibration's tables through the adapter and the `cycle` command (as the CLI parses it): a full-load curve that is
// piecewise linear in torque (so the calibration's linear interpolation reproduces it exactly) with
// characteristic speeds solved by hand, and a torque map linear in speed and fuel.
#include <gtest/gtest.h>
#include "dieselmpc/test_paths.hpp"

#include <cmath>
#include <unistd.h>

#include "dieselmpc/algorithm/exogenous.hpp"
#include "dieselmpc/calibration/tables.hpp"
#include "dieselmpc/cli/cli.hpp"
#include "dieselmpc/common/usage_error.hpp"
#include "dieselmpc/cycles/characteristic_speeds.hpp"
#include "dieselmpc/cycles/from_calibration.hpp"
#include "dieselmpc/cycles/scenario.hpp"

namespace fs = std::filesystem;
using namespace dieselmpc;

namespace {

// 2000 N.m flat 500..1300 rpm, then linear to 1000 N.m at 2000 rpm; motoring -(100 + 0.1 n).
double M_hand(double n) { return n <= 1300 ? 2000.0 : 2000.0 - (n - 1300.0) / 0.7; }

std::shared_ptr<const calibrate::FullLoadCurve> hand_curve() {
  std::vector<calibrate::FullLoadPoint> pts;
  for (double n : {500.0, 1300.0, 2000.0}) {
    calibrate::FullLoadPoint p{};
    p.N_e_rpm = n;
    p.M_max_Nm = M_hand(n);
    p.M_motoring_Nm = -(100.0 + 0.1 * n);
    p.w_inj_mg = (p.M_max_Nm - p.M_motoring_Nm) / 10.0;
    pts.push_back(p);
  }
  return std::make_shared<const calibrate::FullLoadCurve>(pts);
}

// M = 10 w - (100 + 0.1 n): bilinear interpolation reproduces it exactly.
std::shared_ptr<const calibrate::TorqueFuelMap> hand_map() {
  std::vector<double> n = {500, 1300, 2000}, w = {0, 150, 300}, v, wmax;
  for (double ni : n) {
    for (double wj : w) v.push_back(10.0 * wj - (100.0 + 0.1 * ni));
    wmax.push_back((M_hand(ni) + 100.0 + 0.1 * ni) / 10.0);
  }
  return std::make_shared<const calibrate::TorqueFuelMap>(calibrate::Grid2D(n, w, v), wmax);
}

}  // namespace

TEST(FromCalibration, CharacteristicSpeedsOfAPiecewiseLinearCurve) {
  const cycles::EngineCurves e = cycles::engine_curves(hand_curve());
  EXPECT_DOUBLE_EQ(e.n_min_rpm, 500.0);
  EXPECT_DOUBLE_EQ(e.n_max_rpm, 2000.0);
  EXPECT_DOUBLE_EQ(e.n_idle_rpm, 600.0);
  EXPECT_DOUBLE_EQ(e.M_motoring_Nm(1000), -200.0);
  // On the falling part P ~ n (c - n/0.7) with c = 2000 + 1300/0.7: maximum at n = 0.35 c = 1350 rpm.
  const double c = 2000.0 + 1300.0 / 0.7, k = M_PI / 30000.0;
  const double Pmax = 1350.0 * M_hand(1350.0) * k;
  const cycles::WhtcSpeeds w = cycles::whtc_speeds(e);
  EXPECT_NEAR(w.n_Pmax_rpm, 1350.0, 1e-3);
  EXPECT_NEAR(w.P_max_kW, Pmax, 1e-9);
  // n_lo on the flat part: 0.55 Pmax / (2000 k); n_95h: the larger root of n^2/0.7 - c n + 0.95 Pmax / k = 0.
  EXPECT_NEAR(w.n_lo_rpm, 0.55 * Pmax / (2000.0 * k), 1e-6);
  auto high = [&](double f) { return (c + std::sqrt(c * c - 4.0 / 0.7 * f * Pmax / k)) / (2.0 / 0.7); };
  EXPECT_NEAR(w.n_95h_rpm, high(0.95), 1e-6);
  // At 2000 rpm the power is still 2000*1000 k = 209.4 kW = 76.8 % of P_max: n_hi is the range end, flagged.
  ASSERT_GT(2000.0 * 1000.0 * k, 0.70 * Pmax);
  EXPECT_DOUBLE_EQ(w.n_hi_rpm, 2000.0);
  EXPECT_TRUE(w.n_hi_at_range_end);
  EXPECT_FALSE(w.n_95h_at_range_end);
  // Area 600..n_95h: 2000*700 + the trapezoid of the linear part; 51 % of it is on the flat part.
  const double area = 2000.0 * 700.0 + 0.5 * (2000.0 + M_hand(w.n_95h_rpm)) * (w.n_95h_rpm - 1300.0);
  EXPECT_NEAR(w.n_pref_rpm, 600.0 + 0.51 * area / 2000.0, 1e-3);
}

// A second implementation: the calibration's own level search on its curve (FullLoadCurve::lowest/
// highest_speed_at_power_rpm, P_max) against ours, on the hand curve and on the shipped calibration.
void expect_same_speeds(const calibrate::FullLoadCurve& c) {
  const cycles::WhtcSpeeds w = cycles::whtc_speeds(cycles::engine_curves(std::make_shared<const calibrate::FullLoadCurve>(c)));
  EXPECT_NEAR(w.P_max_kW, c.P_max_kW(), 1e-6 * c.P_max_kW());
  EXPECT_NEAR(w.n_Pmax_rpm, c.N_e_Pmax_rpm(), 0.5);
  EXPECT_NEAR(w.n_lo_rpm, c.lowest_speed_at_power_rpm(0.55), 0.01);
  EXPECT_NEAR(w.n_hi_rpm, c.highest_speed_at_power_rpm(0.70), 0.01);
  EXPECT_NEAR(w.n_95h_rpm, c.highest_speed_at_power_rpm(0.95), 0.01);
}

TEST(FromCalibration, SpeedsAgreeWithTheCalibrationsLevelSearch) {
  expect_same_speeds(*hand_curve());
  const fs::path shipped = fs::path(DMPC_TEST_RESOURCES_DIR "/calibration") / calibrate::kFullLoadFile;
  if (!fs::exists(shipped)) GTEST_SKIP() << "no " << shipped;
  expect_same_speeds(calibrate::FullLoadCurve::load(shipped));
}

TEST(FromCalibration, CycleCommandWritesTheInputs) {
  const fs::path dir = fs::temp_directory_path() / ("dmpc_cycles_cal_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  hand_curve()->save(dir / calibrate::kFullLoadFile);
  hand_map()->save(dir / calibrate::kTorqueFuelFile);
  const std::string out = (dir / "whtc_inputs.csv").string(), cal = dir.string();
  std::vector<std::string> args = {"cycle", "whtc", "--calibration", cal, "--step", "0.5", "--output", out, "--quiet"};
  std::vector<char*> argv;
  for (auto& s : args) argv.push_back(s.data());
  ASSERT_EQ(cli::run_command(int(argv.size()), argv.data()), 0);
  auto series = master::load_input_csv(out, master::Interpolation::Linear);
  ASSERT_EQ(series.size(), 3u);
  const auto& N = series[0].second;
  const auto& w = series[1].second;
  EXPECT_DOUBLE_EQ(N.last_time(), 1900.0);
  // Warm-up and first record: idle at zero torque -> fuel (0 + 100 + 60) / 10 = 16 mg.
  EXPECT_DOUBLE_EQ(N.at(50.0), 600.0);
  EXPECT_NEAR(w.at(50.0), 16.0, 1e-9);
  // Each record: fuel of the map at the record's speed and torque, through the file round trip.
  const cycles::EngineCurves e = cycles::engine_curves(hand_curve());
  const cycles::WhtcSpeeds ws = cycles::whtc_speeds(e);
  auto table = cycles::load_whtc(cycles::default_cycles_dir() / "whtc.csv");
  for (std::size_t i = 0; i < table.size(); i += 37) {
    const double t = 100.0 + table.time_s[i];
    const double n = std::clamp(ws.reference_speed_rpm(table.speed_pct[i]), 500.0, 2000.0);
    EXPECT_NEAR(N.at(t), n, 1e-9) << t;
    const double fuel = table.motoring[i] ? 0.0 : (table.torque_pct[i] / 100.0 * M_hand(n) + 100.0 + 0.1 * n) / 10.0;
    EXPECT_NEAR(w.at(t), fuel, 1e-6) << t;
  }
  // step-ramp: torque is the map's at the fuel.
  args = {"cycle", "step-ramp", "--calibration", cal, "--output", (dir / "sr.csv").string(), "--quiet"};
  argv.clear();
  for (auto& s : args) argv.push_back(s.data());
  ASSERT_EQ(cli::run_command(int(argv.size()), argv.data()), 0);
  auto sr = master::load_input_csv(dir / "sr.csv", master::Interpolation::Linear);
  EXPECT_DOUBLE_EQ(sr[1].second.at(45.0), 112.0);
  EXPECT_NEAR(sr[2].second.at(45.0), 10.0 * 112.0 - 240.0, 1e-9);
  fs::remove_all(dir);
}

TEST(FromCalibration, CycleCommandRefusesBadArguments) {
  auto run = [](std::vector<std::string> args) {
    std::vector<char*> argv;
    for (auto& s : args) argv.push_back(s.data());
    try {
      cli::run_command(int(argv.size()), argv.data());
    } catch (const UsageError& e) {
      return std::string(e.what());
    } catch (const std::exception& e) {
      return std::string("error: ") + e.what();
    }
    return std::string("ok");
  };
  EXPECT_EQ(run({"cycle"}), "name the scenario: whtc, ftp or step-ramp");
  EXPECT_EQ(run({"cycle", "nedc"}), "unknown scenario 'nedc'");
  EXPECT_EQ(run({"cycle", "whtc", "--motoring", "half"}), "--motoring must be curve or forty");
  EXPECT_EQ(run({"cycle", "whtc", "--step", "0"}), "--step must be positive");
  EXPECT_EQ(run({"cycle", "whtc", "--step", "x"}), "--step x: not a finite number");
  EXPECT_EQ(run({"cycle", "whtc", "--bogus"}), "unknown option '--bogus'");
  EXPECT_EQ(run({"cycle", "whtc", "ftp"}), "unexpected argument 'ftp'");
  // A missing calibration folder is a file error naming the file.
  const std::string r = run({"cycle", "whtc", "--calibration", "/nonexistent/cal", "--quiet"});
  EXPECT_NE(r.find("/nonexistent/cal/torque_fuel_map.csv"), std::string::npos) << r;
}
