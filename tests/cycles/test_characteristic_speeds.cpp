// Characteristic speeds: the README's worked examples and a synthetic curve solved by hand
// (synthetic_engine.hpp; the expectations below are closed-form solutions written out here).
#include <gtest/gtest.h>

#include <cmath>

#include "dieselmpc/cycles/characteristic_speeds.hpp"
#include "synthetic_engine.hpp"

using namespace dieselmpc::cycles;
using namespace dieselmpc::cycles::testing;

TEST(CharacteristicSpeeds, ReadmeWorkedExamples) {
  // n_idle 600, n_lo 1000, n_pref 1300, n_hi 2100 -> 100 % = 1911 rpm, 50 % = 1256 rpm.
  EXPECT_EQ(std::lround(whtc_reference_speed_rpm(100, 600, 1000, 1300, 2100)), 1911);
  EXPECT_EQ(std::lround(whtc_reference_speed_rpm(50, 600, 1000, 1300, 2100)), 1256);
  EXPECT_NEAR(whtc_reference_speed_rpm(100, 600, 1000, 1300, 2100), 645.0 * 2.0327 + 600.0, 1e-9);
  EXPECT_DOUBLE_EQ(whtc_reference_speed_rpm(0, 600, 1000, 1300, 2100), 600.0);
  // f_ntest 2100, f_nidle 650 -> 40 % = 1230 rpm.
  EXPECT_NEAR(ftp_reference_speed_rpm(40, 2100, 650), 1230.0, 1e-9);
  EXPECT_DOUBLE_EQ(ftp_reference_speed_rpm(0, 2100, 650), 650.0);
  EXPECT_DOUBLE_EQ(ftp_reference_speed_rpm(100, 2100, 650), 2100.0);
}

TEST(CharacteristicSpeeds, PowerOfTheSyntheticCurve) {
  PowerPeak p = power_peak(synthetic_engine());
  EXPECT_NEAR(p.P_max_kW, 300.0, 1e-9);
  EXPECT_NEAR(p.n_Pmax_rpm, 1700.0, 1e-6);
  EXPECT_NEAR(power_kW(1000.0, 3000.0), 1000.0 * 3000.0 * 2.0 * M_PI / 60.0 / 1000.0, 1e-12);
}

TEST(CharacteristicSpeeds, WhtcSpeedsOfTheSyntheticCurve) {
  WhtcSpeeds w = whtc_speeds(synthetic_engine());
  // 55 % of 300 kW = 165 kW on the constant-torque part: n = 165 kW / (2000 N.m * pi/30000).
  EXPECT_NEAR(w.n_lo_rpm, 165.0 / (2000.0 * kW_per_Nm_rpm), 1e-6);  // 787.817
  // 70 % and 95 % on the falling part: 300 - 0.5 (n - 1700) = 210 -> 1880; = 285 -> 1730.
  EXPECT_NEAR(w.n_hi_rpm, 1880.0, 1e-6);
  EXPECT_NEAR(w.n_95h_rpm, 1730.0, 1e-6);
  // Area of M = P/n from 600 to 1730: 2000*700 on the flat part, then (a ln n + b n) on each linear-power
  // segment, with P/(pi/30000) = a + b n.
  const double b2 = (300.0 - kP1300_kW) / 400.0 / kW_per_Nm_rpm, a2 = kP1300_kW / kW_per_Nm_rpm - b2 * 1300.0;
  const double a3 = (300.0 + 0.5 * 1700.0) / kW_per_Nm_rpm, b3 = -0.5 / kW_per_Nm_rpm;
  const double area = 2000.0 * 700.0 + a2 * std::log(1700.0 / 1300.0) + b2 * 400.0 + a3 * std::log(1730.0 / 1700.0) +
                      b3 * 30.0;
  EXPECT_NEAR(w.area_idle_95h_Nm_rpm, area, 1e-6 * area);
  // 51 % of it lies on the flat part: n_pref = 600 + 0.51 area / 2000 (= 1155.97).
  EXPECT_NEAR(w.n_pref_rpm, 600.0 + 0.51 * area / 2000.0, 0.01);
  EXPECT_NEAR(w.n_pref_rpm, 1155.97, 0.01);
  EXPECT_FALSE(w.n_lo_at_range_end || w.n_hi_at_range_end || w.n_95h_at_range_end);
  EXPECT_NEAR(w.reference_speed_rpm(100),
              (0.45 * w.n_lo_rpm + 0.45 * w.n_pref_rpm + 0.1 * w.n_hi_rpm - 600.0) * 2.0327 + 600.0, 1e-9);
}

TEST(CharacteristicSpeeds, FtpTestSpeedOfTheSyntheticCurve) {
  FtpSpeeds f = ftp_speeds(synthetic_engine());
  // max of (n/1700)^2 + (P/300)^2 is 2 at 1700 rpm (both rise before, the sum falls after since
  // 2/1700 < 2/600); the 98 % level 1.96 is crossed once on each side, each a quadratic in n.
  EXPECT_NEAR(f.sum_max, 2.0, 1e-9);
  auto root = [](double A, double B, double C, double lo, double hi) {
    for (double s : {+1.0, -1.0}) {
      double x = (-B + s * std::sqrt(B * B - 4 * A * C)) / (2 * A);
      if (x >= lo && x <= hi) return x;
    }
    return std::nan("");
  };
  // Rising side: p = d + c n with c = (300 - P1300)/400/300, d = P1300/300 - 1300 c.
  const double c = (300.0 - kP1300_kW) / 400.0 / 300.0, d = kP1300_kW / 300.0 - 1300.0 * c;
  const double lo = root(1.0 / (1700.0 * 1700.0) + c * c, 2 * c * d, d * d - 1.96, 1300, 1700);
  // Falling side: p = e + g n with g = -1/600, e = 1 + 1700/600.
  const double g = -1.0 / 600.0, e = 1.0 + 1700.0 / 600.0;
  const double hi = root(1.0 / (1700.0 * 1700.0) + g * g, 2 * e * g, e * e - 1.96, 1700, 2000);
  EXPECT_NEAR(f.f_nlow98_rpm, lo, 1e-6);   // 1675.44
  EXPECT_NEAR(f.f_nhigh98_rpm, hi, 1e-6);  // 1719.07
  EXPECT_NEAR(f.f_ntest_rpm, 0.5 * (lo + hi), 1e-6);
  EXPECT_NEAR(f.f_ntest_rpm, 1697.26, 0.01);
  EXPECT_DOUBLE_EQ(f.f_nidle_rpm, 600.0);
}

TEST(CharacteristicSpeeds, LevelsBeyondTheRangeAreFlaggedAtItsEnd) {
  // Cut the synthetic curve at 1800 rpm: power there is 250 kW > 70 % of 300 kW, so n_hi is the range end.
  EngineCurves e = synthetic_engine();
  e.n_max_rpm = 1800;
  WhtcSpeeds w = whtc_speeds(e);
  EXPECT_TRUE(w.n_hi_at_range_end);
  EXPECT_DOUBLE_EQ(w.n_hi_rpm, 1800.0);
  EXPECT_FALSE(w.n_95h_at_range_end);
  EXPECT_NEAR(w.n_95h_rpm, 1730.0, 1e-6);
}

TEST(CharacteristicSpeeds, BadCurvesAreRefused) {
  EngineCurves e = synthetic_engine();
  e.M_max_Nm = nullptr;
  EXPECT_THROW(whtc_speeds(e), std::invalid_argument);
  e = synthetic_engine();
  e.n_idle_rpm = 400;
  EXPECT_THROW(ftp_speeds(e), std::invalid_argument);
  e = synthetic_engine();
  e.M_max_Nm = [](double n) { return n > 1000 ? std::nan("") : 1000.0; };
  EXPECT_THROW(whtc_speeds(e), std::runtime_error);
  e = synthetic_engine();
  e.M_max_Nm = [](double) { return 0.0; };
  EXPECT_THROW(whtc_speeds(e), std::runtime_error);
}
