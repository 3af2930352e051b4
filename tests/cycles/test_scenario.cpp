// Scenarios: warm-up hold, set-point interpolation, torque -> fuel with motoring, the step/ramp file, and
// the CSV the master reads back. Expected values are worked out by hand from synthetic_engine.hpp.
#include <gtest/gtest.h>
#include "dieselmpc/test_paths.hpp"

#include <cmath>
#include <fstream>

#include "dieselmpc/algorithm/exogenous.hpp"
#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/cycles/scenario.hpp"
#include "synthetic_engine.hpp"

namespace fs = std::filesystem;
using namespace dieselmpc::cycles;
using namespace dieselmpc::cycles::testing;
using dieselmpc::csv::CsvError;

namespace {

CycleTable four_records() {
  return parse_cycle(
      "time_s,speed_norm_pct,torque_norm_pct,motoring\n1,0,0,0\n2,50,40,0\n3,50,,1\n4,0,0,0\n", "four.csv", {}, "WHTC",
      CycleKind::Whtc);
}

std::size_t index_at(const Scenario& s, double t) {
  for (std::size_t k = 0; k < s.size(); ++k)
    if (std::abs(s.t_s[k] - t) < 1e-9) return k;
  ADD_FAILURE() << "no grid point at " << t;
  return 0;
}

double fuel(double n, double M) { return 0.1 * (M + 100.0 + 0.1 * n); }  // linear_fuel_map above motoring

}  // namespace

TEST(Scenario, CycleWarmupInterpolationAndFuel) {
  const EngineCurves e = synthetic_engine();
  ReferenceCycle r = denormalize(four_records(), e);
  const double n50 = r.N_e_rpm[1];  // 1070.27
  Scenario s = cycle_scenario(r, e, linear_fuel_map(), {0.25, 10.0});
  EXPECT_EQ(s.warmup_s, 10.0);
  ASSERT_EQ(s.size(), 57u);  // 0 .. 14 s by 0.25
  EXPECT_DOUBLE_EQ(s.end_s(), 14.0);
  // Warm-up and the first record: idle, zero torque, the fuel for zero torque at 600 rpm (16 mg).
  for (double t : {0.0, 5.0, 10.0, 11.0}) {
    auto k = index_at(s, t);
    EXPECT_DOUBLE_EQ(s.N_e_rpm[k], 600.0) << t;
    EXPECT_DOUBLE_EQ(s.M_ref_Nm[k], 0.0) << t;
    EXPECT_NEAR(s.w_inj_trg_mg[k], 16.0, 1e-12) << t;
  }
  // Half-way from idle to (50 %, 40 %): speed and torque interpolated, fuel from the map there.
  auto k = index_at(s, 11.5);
  EXPECT_NEAR(s.N_e_rpm[k], 0.5 * (600.0 + n50), 1e-9);
  EXPECT_NEAR(s.M_ref_Nm[k], 400.0, 1e-9);
  EXPECT_NEAR(s.w_inj_trg_mg[k], fuel(s.N_e_rpm[k], 400.0), 1e-9);
  // Half-way from 800 N.m to the motoring torque at the same speed: still above closed throttle.
  const double M_mot50 = -(100.0 + 0.1 * n50);
  k = index_at(s, 12.5);
  EXPECT_NEAR(s.M_ref_Nm[k], 0.5 * (800.0 + M_mot50), 1e-9);
  EXPECT_NEAR(s.w_inj_trg_mg[k], fuel(n50, 0.5 * (800.0 + M_mot50)), 1e-9);
  EXPECT_EQ(s.motoring[k], 0);
  // The motoring record itself: zero fuel.
  k = index_at(s, 13.0);
  EXPECT_EQ(s.motoring[k], 1);
  EXPECT_EQ(s.w_inj_trg_mg[k], 0.0);
  EXPECT_NEAR(s.M_ref_Nm[k], M_mot50, 1e-9);
  // Three quarters from motoring to idle: demand -51.8 N.m is above the motoring torque at 717.6 rpm.
  k = index_at(s, 13.75);
  const double n = n50 + 0.75 * (600.0 - n50), M = 0.25 * M_mot50;
  EXPECT_NEAR(s.N_e_rpm[k], n, 1e-9);
  EXPECT_NEAR(s.w_inj_trg_mg[k], fuel(n, M), 1e-9);

  // With -40 % of full load for motoring the demand a quarter of the way back (-600 N.m) is below the
  // closed-throttle torque: zero fuel.
  DenormalizeOptions forty;
  forty.whtc_motoring = WhtcMotoring::FortyPercentFullLoad;
  Scenario s40 = cycle_scenario(denormalize(four_records(), e, forty), e, linear_fuel_map(), {0.25, 10.0});
  k = index_at(s40, 13.25);
  EXPECT_NEAR(s40.M_ref_Nm[k], -600.0, 1e-9);
  EXPECT_EQ(s40.w_inj_trg_mg[k], 0.0);
  EXPECT_EQ(s40.motoring[k], 1);
}

TEST(Scenario, FullLoadDemandIsCappedAtTheCurve) {
  // Two 100 % records at 1700 and 2000 rpm: the curve M = P/n is convex there, so the interpolated
  // torque at 1850 rpm (1200.7 N.m) is above the curve (1161.4 N.m); the fuel asks for the curve's torque.
  EngineCurves e = synthetic_engine();
  ReferenceCycle r;
  r.name = "hand";
  r.kind = CycleKind::Whtc;
  r.time_s = {1, 2};
  r.N_e_rpm = {1700, 2000};
  r.M_ref_Nm = {e.M_max_Nm(1700), e.M_max_Nm(2000)};
  r.motoring = {0, 0};
  r.clamped = {0, 0};
  Scenario s = cycle_scenario(r, e, linear_fuel_map(), {0.5, 0.0});
  const double n = 1850, M_lin = 0.5 * (r.M_ref_Nm[0] + r.M_ref_Nm[1]);
  auto k = index_at(s, 1.5);
  EXPECT_NEAR(s.N_e_rpm[k], n, 1e-9);
  EXPECT_NEAR(s.M_ref_Nm[k], M_lin, 1e-9);
  ASSERT_GT(M_lin, e.M_max_Nm(n));
  EXPECT_NEAR(s.w_inj_trg_mg[k], fuel(n, e.M_max_Nm(n)), 1e-9);
}

TEST(Scenario, WhtcAndFtpOnTheSyntheticEngine) {
  const EngineCurves e = synthetic_engine();
  for (auto cycle : {load_whtc(fs::path(DMPC_TEST_CYCLES_DIR) / "whtc.csv"), load_ftp(fs::path(DMPC_TEST_CYCLES_DIR) / "ftp_hd.csv")}) {
    ReferenceCycle r = denormalize(cycle, e);
    EXPECT_EQ(r.clamped_count(), 0u) << cycle.name;
    Scenario s = cycle_scenario(r, e, linear_fuel_map(), {0.1, kCycleWarmup_s});
    EXPECT_NEAR(s.end_s(), 100.0 + cycle.time_s.back(), 1e-12);
    EXPECT_EQ(s.size(), std::size_t(std::lround(s.end_s() / 0.1)) + 1);
    for (std::size_t i = 0; i < cycle.size(); ++i) {
      auto k = static_cast<std::size_t>(std::lround((100.0 + cycle.time_s[i]) / 0.1));
      ASSERT_NEAR(s.t_s[k], 100.0 + cycle.time_s[i], 1e-9);
      EXPECT_NEAR(s.N_e_rpm[k], r.N_e_rpm[i], 1e-9);
      if (cycle.motoring[i]) {
        EXPECT_EQ(s.w_inj_trg_mg[k], 0.0) << cycle.name << " record " << i + 1;
      } else {
        EXPECT_NEAR(s.w_inj_trg_mg[k], fuel(r.N_e_rpm[i], r.M_ref_Nm[i]), 1e-9) << cycle.name << " record " << i + 1;
      }
    }
    for (double w : s.w_inj_trg_mg) ASSERT_GE(w, 0.0);
  }
}

TEST(Scenario, StepRampFileOfTheProject) {
  StepRampCase sr = load_step_ramp(fs::path(DMPC_TEST_CYCLES_DIR) / "step_ramp.csv");
  ASSERT_GE(sr.t_s.size(), 4u);
  EXPECT_EQ(sr.t_s.front(), 0.0);
  const FuelMap m = linear_fuel_map();
  Scenario s = step_ramp_scenario(sr, m);
  EXPECT_EQ(s.warmup_s, 30.0);
  EXPECT_EQ(s.step_s, 0.05);
  EXPECT_NEAR(s.end_s(), 30.0 + sr.duration_s(), 1e-12);
  EXPECT_EQ(s.t_s[3], 0.15);  // k / 20, the double nearest 0.15 (k * 0.05 is 0.15000000000000002)
  EXPECT_EQ(s.t_s[1999], 99.95);
  // The documented case: 1400 rpm / 80 mg, tip-in to 112 mg at 10 s, back at 25 s, ramp to 1700 rpm 40..50 s.
  auto at = [&](double t) { return index_at(s, t); };
  EXPECT_DOUBLE_EQ(s.w_inj_trg_mg[at(0.0)], 80.0);
  EXPECT_DOUBLE_EQ(s.w_inj_trg_mg[at(39.95)], 80.0);
  EXPECT_DOUBLE_EQ(s.w_inj_trg_mg[at(40.0)], 112.0);  // the step applies from its time on
  EXPECT_DOUBLE_EQ(s.w_inj_trg_mg[at(54.95)], 112.0);
  EXPECT_DOUBLE_EQ(s.w_inj_trg_mg[at(55.0)], 80.0);
  EXPECT_DOUBLE_EQ(s.N_e_rpm[at(70.0)], 1400.0);
  EXPECT_NEAR(s.N_e_rpm[at(75.0)], 1550.0, 1e-9);
  EXPECT_DOUBLE_EQ(s.N_e_rpm[at(80.0)], 1700.0);
  EXPECT_NEAR(s.M_ref_Nm[at(75.0)], m.torque_Nm(1550.0, 80.0), 1e-9);
}

TEST(Scenario, StepRampErrorsNameFileAndLine) {
  auto expect = [](const std::string& text, std::size_t line, const std::string& what) {
    try {
      parse_step_ramp(text, "sr.csv");
      FAIL() << text;
    } catch (const CsvError& e) {
      EXPECT_EQ(e.line(), line) << e.what();
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  const std::string h = "time_s,N_e,w_inj_trg\n";
  expect(h + "1,1400,80\n2,1400,80\n", 2, "first row must be at time 0");
  expect(h + "0,1400,80\n5,1400,80\n4,1400,80\n", 4, "goes back");
  expect(h + "0,1400,80\n5,1400,80\n5,1400,90\n5,1400,95\n", 5, "third row");
  expect(h + "0,2400,80\n5,1400,80\n", 2, "outside the plant");
  expect(h + "0,1400,-1\n5,1400,80\n", 2, "negative fuel");
  expect(h + "s,rpm,mg\n0,1400,80\n", 2, "unit of w_inj_trg must be 'mg/stroke'");
  expect(h + "0,1400,x\n", 2, "not a finite number");
  expect("time_s,N_e\n", 1, "missing column 'w_inj_trg'");
  EXPECT_NO_THROW(parse_step_ramp(h + "[s],[rpm],[mg/stroke]\n0,1400,80\n5,1400,80\n", "ok.csv"));
}

TEST(Scenario, CsvIsWhatTheMasterReadsBack) {
  const EngineCurves e = synthetic_engine();
  Scenario s = cycle_scenario(denormalize(four_records(), e), e, linear_fuel_map(), {0.25, 10.0});
  fs::path file = fs::temp_directory_path() / ("dmpc_cycles_" + std::to_string(::getpid()) + ".csv");
  write_scenario_csv(file, s, {"made by test_cycles"});
  auto series = dieselmpc::master::load_input_csv(file, dieselmpc::master::Interpolation::Linear);
  ASSERT_EQ(series.size(), 3u);
  EXPECT_EQ(series[0].first, "N_e");
  EXPECT_EQ(series[1].first, "w_inj_trg");
  EXPECT_EQ(series[2].first, "M_e_ref");
  for (std::size_t k = 0; k < s.size(); ++k) {
    EXPECT_EQ(series[0].second.at(s.t_s[k]), s.N_e_rpm[k]);
    EXPECT_EQ(series[1].second.at(s.t_s[k]), s.w_inj_trg_mg[k]);
    EXPECT_EQ(series[2].second.at(s.t_s[k]), s.M_ref_Nm[k]);
  }
  auto table = dieselmpc::csv::read_csv(file);
  EXPECT_EQ(table.unit("w_inj_trg"), "mg/stroke");
  EXPECT_EQ(table.unit("time"), "s");
  // The in-process form is the same signal.
  auto inputs = s.as_inputs();
  EXPECT_EQ(inputs[1].second.at(12.5), s.w_inj_trg_mg[index_at(s, 12.5)]);
  fs::remove(file);
}
