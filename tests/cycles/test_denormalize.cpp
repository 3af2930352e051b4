// Denormalization of hand-made cycles against the synthetic curve, values worked out by hand.
#include <gtest/gtest.h>

#include <cmath>

#include "dieselmpc/cycles/denormalize.hpp"
#include "synthetic_engine.hpp"

using namespace dieselmpc::cycles;
using namespace dieselmpc::cycles::testing;

namespace {

CycleTable hand_cycle(CycleKind kind) {
  const char* text =
      "time_s,speed_norm_pct,torque_norm_pct,motoring\n"
      "1,0,0,0\n"
      "2,50,40,0\n"
      "3,50,,1\n"
      "4,100,100,0\n"
      "5,-5,0,0\n"
      "6,115,,1\n";
  return parse_cycle(text, "hand.csv", {}, kind == CycleKind::Whtc ? "WHTC" : "FTP", kind);
}

}  // namespace

TEST(Denormalize, WhtcRecordsOnTheSyntheticCurve) {
  const EngineCurves e = synthetic_engine();
  const WhtcSpeeds w = whtc_speeds(e);
  ReferenceCycle r = denormalize(hand_cycle(CycleKind::Whtc), e);
  ASSERT_EQ(r.size(), 6u);
  ASSERT_TRUE(r.whtc);
  EXPECT_FALSE(r.ftp);
  const double span = (0.45 * w.n_lo_rpm + 0.45 * w.n_pref_rpm + 0.1 * w.n_hi_rpm - 600.0) * 2.0327;  // 940.54
  EXPECT_NEAR(span, 940.54, 0.01);
  EXPECT_DOUBLE_EQ(r.N_e_rpm[0], 600.0);
  EXPECT_DOUBLE_EQ(r.M_ref_Nm[0], 0.0);
  EXPECT_NEAR(r.N_e_rpm[1], 600.0 + 0.5 * span, 1e-9);
  EXPECT_NEAR(r.M_ref_Nm[1], 0.4 * 2000.0, 1e-9);  // 1070 rpm is on the 2000 N.m plateau
  EXPECT_EQ(r.motoring[2], 1);
  EXPECT_NEAR(r.M_ref_Nm[2], -(100.0 + 0.1 * r.N_e_rpm[2]), 1e-9);  // the motoring curve (default)
  // 100 % speed = 1540.5 rpm, on the rising-power part: M = P(n)/n.
  EXPECT_NEAR(r.N_e_rpm[3], 600.0 + span, 1e-9);
  EXPECT_NEAR(r.M_ref_Nm[3], synthetic_power_kW(r.N_e_rpm[3]) / (r.N_e_rpm[3] * kW_per_Nm_rpm), 1e-9);
  EXPECT_NEAR(r.N_e_rpm[4], 600.0 - 0.05 * span, 1e-9);  // 553: inside the range, not clamped
  EXPECT_EQ(r.clamped_count(), 0u);
  EXPECT_EQ(r.motoring, (std::vector<std::uint8_t>{0, 0, 1, 0, 0, 1}));

  DenormalizeOptions forty;
  forty.whtc_motoring = WhtcMotoring::FortyPercentFullLoad;
  ReferenceCycle r40 = denormalize(hand_cycle(CycleKind::Whtc), e, forty);
  EXPECT_NEAR(r40.M_ref_Nm[2], -0.4 * 2000.0, 1e-9);
  EXPECT_NEAR(r40.M_ref_Nm[1], r.M_ref_Nm[1], 0.0);
}

TEST(Denormalize, FtpRecordsAndMotoringAtClosedThrottle) {
  const EngineCurves e = synthetic_engine();
  const FtpSpeeds f = ftp_speeds(e);
  DenormalizeOptions forty;  // the FTP ignores the WHTC's motoring option
  forty.whtc_motoring = WhtcMotoring::FortyPercentFullLoad;
  ReferenceCycle r = denormalize(hand_cycle(CycleKind::Ftp), e, forty);
  ASSERT_TRUE(r.ftp);
  const double span = f.f_ntest_rpm - 600.0;  // 1097.26
  EXPECT_NEAR(r.N_e_rpm[1], 600.0 + 0.5 * span, 1e-9);
  EXPECT_NEAR(r.M_ref_Nm[1], 800.0, 1e-9);
  EXPECT_NEAR(r.M_ref_Nm[2], -(100.0 + 0.1 * r.N_e_rpm[2]), 1e-9);
  EXPECT_NEAR(r.N_e_rpm[3], f.f_ntest_rpm, 1e-9);
  EXPECT_NEAR(r.N_e_formula_rpm[5], 600.0 + 1.15 * span, 1e-9);  // 1861.9, inside
}

TEST(Denormalize, SpeedsAreClampedToThePlantRangeAndCounted) {
  // Idle at 520 rpm: -5 % of the FTP's span falls below the plant's 500 rpm.
  EngineCurves e = synthetic_engine();
  e.n_idle_rpm = 520;
  const FtpSpeeds f = ftp_speeds(e);
  ReferenceCycle r = denormalize(hand_cycle(CycleKind::Ftp), e);
  const double low = 520.0 - 0.05 * (f.f_ntest_rpm - 520.0);
  ASSERT_LT(low, 500.0);
  EXPECT_NEAR(r.N_e_formula_rpm[4], low, 1e-9);
  EXPECT_DOUBLE_EQ(r.N_e_rpm[4], 500.0);
  EXPECT_EQ(r.clamped[4], 1);
  EXPECT_EQ(r.clamped_low, 1u);
  EXPECT_EQ(r.clamped_high, 0u);
  EXPECT_DOUBLE_EQ(r.M_ref_Nm[4], 0.0);

  // A plant that stops at 1400 rpm with a flat 1000 N.m curve: power peaks at the range end, so the 98 %
  // speeds are 1400 sqrt(0.98) and 1400 (flagged), f_ntest their mean (1392.96); the FTP's 115 % record
  // (1511.9 rpm) and 100 % of a fired one stay, 115 % clamps high with its torque at 1400 rpm.
  e = synthetic_engine();
  e.n_max_rpm = 1400;
  e.M_max_Nm = [](double) { return 1000.0; };
  const FtpSpeeds f14 = ftp_speeds(e);
  EXPECT_NEAR(f14.f_nlow98_rpm, 1400.0 * std::sqrt(0.98), 1e-6);
  EXPECT_DOUBLE_EQ(f14.f_nhigh98_rpm, 1400.0);
  EXPECT_TRUE(f14.high98_at_range_end);
  EXPECT_NEAR(f14.f_ntest_rpm, 0.5 * (1400.0 * std::sqrt(0.98) + 1400.0), 1e-6);
  ReferenceCycle rh = denormalize(hand_cycle(CycleKind::Ftp), e);
  EXPECT_NEAR(rh.N_e_formula_rpm[5], 600.0 + 1.15 * (f14.f_ntest_rpm - 600.0), 1e-9);
  EXPECT_EQ(rh.clamped_high, 1u);
  EXPECT_EQ(rh.clamped_low, 0u);
  EXPECT_EQ(rh.clamped, (std::vector<std::uint8_t>{0, 0, 0, 0, 0, 1}));
  EXPECT_DOUBLE_EQ(rh.N_e_rpm[5], 1400.0);
  EXPECT_NEAR(rh.M_ref_Nm[5], -(100.0 + 140.0), 1e-9);
  EXPECT_NEAR(rh.N_e_rpm[3], f14.f_ntest_rpm, 1e-9);
  EXPECT_NEAR(rh.M_ref_Nm[3], 1000.0, 1e-9);
  bool mentions = false;
  for (const auto& line : rh.describe()) mentions |= line.find("1 of 6 records (0 below, 1 above)") != std::string::npos;
  EXPECT_TRUE(mentions);
}

TEST(Denormalize, OtherCyclesHaveNoRule) {
  CycleTable t = parse_cycle("time_s,speed_norm_pct,torque_norm_pct,motoring\n1,0,0,0\n", "x.csv");
  EXPECT_THROW(denormalize(t, synthetic_engine()), std::invalid_argument);
}
