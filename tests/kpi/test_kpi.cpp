// KPIs on series small enough to work out by hand; each expected number is derived in the comment above it.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/kpi/idle.hpp"
#include "dieselmpc/kpi/kpi.hpp"

using namespace dieselmpc::kpi;
using V = std::vector<double>;

namespace {
const V tN = {0, 1, 2, 3, 4}, NOx = {0, 100, 100, 50, 0};
const V tS = {0, 2, 4, 6}, soot = {1, 3, 3, 1};
}  // namespace

TEST(Kpi, TrapezoidalIntegralAndWindowClipping) {
  // 0..1: 50, 1..2: 100, 2..3: 75, 3..4: 25 -> 250 ppm.s
  EXPECT_DOUBLE_EQ(integral({tN, NOx}), 250.0);
  // Skipping 0..0.5 (the triangle 0.5 * 50 / 2 = 12.5): 237.5
  EXPECT_DOUBLE_EQ(integral({tN, NOx}, {0.5, 10}), 237.5);
  // 2.5..3.5: values 75 at 2.5, 50 at 3, 25 at 3.5 -> 0.5 (75+50)/2 + 0.5 (50+25)/2 = 50
  EXPECT_DOUBLE_EQ(integral({tN, NOx}, {2.5, 3.5}), 50.0);
  EXPECT_DOUBLE_EQ(covered_duration({tN, NOx}, {2.5, 99}), 1.5);
}

TEST(Kpi, PeakIsThatOfThePiecewiseLinearSignalInTheWindow) {
  Peak p = peak({tN, NOx});
  EXPECT_DOUBLE_EQ(p.value, 100.0);
  EXPECT_DOUBLE_EQ(p.t_s, 1.0);  // first time reached
  p = peak({tN, NOx}, {2.5, 4});
  EXPECT_DOUBLE_EQ(p.value, 75.0);  // at the clipped edge, interpolated
  EXPECT_DOUBLE_EQ(p.t_s, 2.5);
}

TEST(Kpi, TroughIsTheMinimumInTheWindow) {
  // NOx 0, 100, 100, 50, 0 at t = 0..4: minimum 0 first at t = 0; in [1.5, 3.5] it is 25 at the clipped
  // right edge (50 + (0 - 50) * 0.5).
  Peak p = trough({tN, NOx});
  EXPECT_DOUBLE_EQ(p.value, 0.0);
  EXPECT_DOUBLE_EQ(p.t_s, 0.0);
  p = trough({tN, NOx}, {1.5, 3.5});
  EXPECT_DOUBLE_EQ(p.value, 25.0);
  EXPECT_DOUBLE_EQ(p.t_s, 3.5);
}

TEST(Kpi, TimeWeightedAverageAndViolationTime) {
  // integral 0..6 = 4 + 6 + 4 = 14 -> 14 / 6
  EXPECT_DOUBLE_EQ(time_average({tS, soot}), 14.0 / 6.0);
  // above 2: from 1 s (crossing on the way up), 2..4, until 5 s -> 4 s
  EXPECT_DOUBLE_EQ(time_above({tS, soot}, 2.0), 4.0);
  // at the peak value itself nothing is strictly above
  EXPECT_DOUBLE_EQ(time_above({tS, soot}, 3.0), 0.0);
  // above 2 within [1.5, 4.5]: 1.5..4.5 all above -> 3 s
  EXPECT_DOUBLE_EQ(time_above({tS, soot}, 2.0, {1.5, 4.5}), 3.0);
  // average over [3, 6]: 3 on 3..4 (3), then 3 -> 1 over 4..6 (4) -> 7 / 3
  EXPECT_DOUBLE_EQ(time_average({tS, soot}, {3, 6}), 7.0 / 3.0);
}

TEST(Kpi, EmissionsSummarySkipsTheWarmup) {
  // A warm-up spike at 0..10 s that must not count, then the hand series shifted by 10 s.
  V t = {0, 5, 10, 11, 12, 13, 14}, nox = {5000, 5000, 0, 100, 100, 50, 0};
  V s = {90, 90, 1, 3, 3, 1, 1};
  EmissionsOptions o;
  o.window = Window::after_warmup(10);
  o.soot_max_pct = 2.0;
  EmissionsKpi k = emissions_kpi(t, nox, s, o);
  EXPECT_DOUBLE_EQ(k.cumulative_NOx_ppm_s, 250.0);
  EXPECT_DOUBLE_EQ(k.peak_NOx_ppm, 100.0);
  EXPECT_DOUBLE_EQ(k.t_peak_NOx_s, 11.0);
  // soot 1,3,3,1,1 at 10..14: integral 2 + 3 + 2 + 1 = 8 over 4 s
  EXPECT_DOUBLE_EQ(k.average_soot_pct, 2.0);
  EXPECT_DOUBLE_EQ(k.peak_soot_pct, 3.0);
  // above 2: 10.5 .. 12.5
  EXPECT_DOUBLE_EQ(k.soot_violation_s, 2.0);
  EXPECT_DOUBLE_EQ(k.duration_s, 4.0);
  // Without the window the warm-up counts: 5 * 5000 + 5 * 5000 / 2 + 250
  EXPECT_DOUBLE_EQ(emissions_kpi(t, nox, s).cumulative_NOx_ppm_s, 25000.0 + 12500.0 + 250.0);
}

TEST(Kpi, PercentChangeAgainstBaseline) {
  EXPECT_DOUBLE_EQ(percent_change(90, 100), -10.0);
  EXPECT_DOUBLE_EQ(percent_change(110, 100), 10.0);
  EXPECT_DOUBLE_EQ(percent_change(-90, -100), 10.0);
  EXPECT_THROW(percent_change(1, 0), std::invalid_argument);
  EmissionsKpi base, run;
  base.cumulative_NOx_ppm_s = 1000;
  base.peak_NOx_ppm = 200;
  base.average_soot_pct = 2;
  base.peak_soot_pct = 8;
  run.cumulative_NOx_ppm_s = 933.05;
  run.peak_NOx_ppm = 181.87;
  run.average_soot_pct = 2.28142;
  run.peak_soot_pct = 9.19568;
  EmissionsChange c = change_against(run, base);
  EXPECT_NEAR(c.cumulative_NOx_pct, -6.695, 1e-9);
  EXPECT_NEAR(c.peak_NOx_pct, -9.065, 1e-9);
  EXPECT_NEAR(c.average_soot_pct, 14.071, 1e-9);
  EXPECT_NEAR(c.peak_soot_pct, 14.946, 1e-9);
}

TEST(Kpi, JumpsAreInstantaneous) {
  V t = {0, 1, 1, 2}, v = {0, 0, 10, 10};
  EXPECT_DOUBLE_EQ(integral({t, v}), 10.0);
  EXPECT_DOUBLE_EQ(time_above({t, v}, 5.0), 1.0);
  EXPECT_DOUBLE_EQ(peak({t, v}).t_s, 1.0);
}

namespace {
// Target 1 until 9 s, 2 from 10 s (1 s samples); actual = target + 0.1 except the lag at 10 and 11 s.
struct StepTrack {
  V t, target, actual;
  StepTrack() {
    for (int i = 0; i <= 20; ++i) {
      t.push_back(i);
      target.push_back(i < 10 ? 1.0 : 2.0);
      actual.push_back(target.back() + 0.1);
    }
    actual[10] = 1.1;  // e = -0.9
    actual[11] = 1.6;  // e = -0.4
  }
};
}  // namespace

TEST(Kpi, SteadyStateMask) {
  StepTrack s;
  auto m = steady_state_mask(s.t, s.target, 0.0, 3.0);
  // steady where the last 3 s held one value: 3..9 and 13..20 (10, 11, 12 look back across the move)
  for (int i = 0; i <= 20; ++i) EXPECT_EQ(m[i], (i >= 3 && i <= 9) || i >= 13) << i;
  // A ramp of 0.01 per second moves 0.03 in 3 s: steady for a band of 0.05, not for 0.02.
  V t, ramp;
  for (int i = 0; i <= 10; ++i) {
    t.push_back(0.5 * i);
    ramp.push_back(0.005 * i);
  }
  auto wide = steady_state_mask(t, ramp, 0.05, 3.0), narrow = steady_state_mask(t, ramp, 0.02, 3.0);
  for (int i = 0; i <= 10; ++i) {
    EXPECT_EQ(wide[i], i >= 6) << i;
    EXPECT_FALSE(narrow[i]) << i;
  }
  // Lookback start between samples: at t = 4.6 with samples 0, 2, 4, 4.6 and a target that is 0 at 0 s and
  // 1 from 2 s on, the window [1.6, 4.6] starts at 0.8 (interpolated) -> range 0.2.
  V t2 = {0, 2, 4, 4.6}, y2 = {0, 1, 1, 1};
  EXPECT_TRUE(steady_state_mask(t2, y2, 0.2 + 1e-12, 3.0)[3]);
  EXPECT_FALSE(steady_state_mask(t2, y2, 0.19, 3.0)[3]);
}

TEST(Kpi, TrackingErrorRmsAndSteadyState) {
  StepTrack s;
  TrackingOptions o;
  o.steady_band = 0.0;
  o.steady_min_s = 3.0;
  TrackingKpi k = tracking_kpi(s.t, s.target, s.actual, o);
  // e^2 = 0.01 everywhere but 0.81 at 10 s and 0.16 at 11 s: trapezoid = 0.2 + (0.40 + 0.475 + 0.075) = 1.15
  EXPECT_NEAR(k.rms, std::sqrt(1.15 / 20.0), 1e-12);
  EXPECT_NEAR(k.max_abs, 0.9, 1e-12);
  // steady segments 3..9 and 13..20: 13 s, where e = 0.1
  EXPECT_NEAR(k.steady_time_s, 13.0, 1e-12);
  EXPECT_NEAR(k.steady_rms, 0.1, 1e-12);
  EXPECT_NEAR(k.steady_mean, 0.1, 1e-12);
  EXPECT_DOUBLE_EQ(k.duration_s, 20.0);
  // After a 5 s warm-up: 5..9 and 13..20
  o.window = Window::after_warmup(5);
  k = tracking_kpi(s.t, s.target, s.actual, o);
  EXPECT_NEAR(k.steady_time_s, 11.0, 1e-12);
  EXPECT_DOUBLE_EQ(k.duration_s, 15.0);
  // An offset in the second plateau shows in the steady-state mean: -0.1 on 13..20 -> (0.4 - 0.7) / 11
  for (int i = 13; i <= 20; ++i) s.actual[i] = 1.9;
  k = tracking_kpi(s.t, s.target, s.actual, o);
  EXPECT_NEAR(k.steady_mean, (0.1 * 4 - 0.1 * 7) / 11.0, 1e-12);
  EXPECT_NEAR(k.steady_rms, 0.1, 1e-12);
}

TEST(Kpi, BadSeriesAreRefusedWithTheSignalAndSample) {
  auto msg = [](auto f) {
    try {
      f();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  V t = {0, 1, 2}, bad = {0, std::nan(""), 1}, back = {0, 2, 1};
  EXPECT_NE(msg([&] { emissions_kpi(t, bad, t); }).find("NOx: sample 1 (t = 1 s) is not finite"), std::string::npos);
  EXPECT_NE(msg([&] { integral({back, t, "x"}); }).find("x: time goes back at sample 2"), std::string::npos);
  EXPECT_NE(msg([&] { integral({t, V{1, 2}, "y"}); }).find("y: 3 times but 2 values"), std::string::npos);
  EXPECT_NE(msg([&] { integral({t, t, "z"}, {5, 9}); }).find("z: no samples span the window"), std::string::npos);
  EXPECT_NE(msg([&] { integral({t, t}, {3, 1}); }).find("window"), std::string::npos);
}

TEST(Kpi, FromAResultsTable) {
  auto table = dieselmpc::csv::parse_csv("time,em.NOx,em.soot,p_im_trg,p_im\ns,ppm,%,kPa,kPa\n0,0,1,100,100\n1,100,3,100,101\n"
                                         "2,100,3,100,101\n3,50,1,100,101\n4,0,1,100,101\n",
                                         "results.csv");
  EmissionsKpi k = emissions_kpi(table, "time", "em.NOx", "em.soot");
  EXPECT_DOUBLE_EQ(k.cumulative_NOx_ppm_s, 250.0);
  // soot 1,3,3,1,1: 2 + 3 + 2 + 1 = 8 over 4 s
  EXPECT_DOUBLE_EQ(k.average_soot_pct, 2.0);
  TrackingKpi tr = tracking_kpi(table, "time", "p_im_trg", "p_im", {{1, 4}, 0.0, 1.0});
  EXPECT_DOUBLE_EQ(tr.rms, 1.0);
  EXPECT_DOUBLE_EQ(tr.steady_time_s, 3.0);
  EXPECT_THROW(emissions_kpi(table, "time", "NOx", "em.soot"), std::runtime_error);
}

// Requested 100, 100, 200, 200 N.m at t = 0, 1, 2, 3 s, delivered 100, 100, 100, 200: the deficit is
// 0, 0, 100, 0, so e^2 is 0 on [0, 1], rises linearly to 1e4 on [1, 2] and falls back on [2, 3]:
// integral 1e4 (trapezoidal), mean over 3 s 3333.3, RMS 57.735 N.m. The limiter flag 0, 1, 1, 0 is above 0.5
// from 0.5 s to 2.5 s: 2 s.
TEST(DriveKpi, TorqueDeficitRmsAndSmokeLimiterTimeByHand) {
  const std::vector<double> t{0, 1, 2, 3}, req{100, 100, 200, 200}, del{100, 100, 100, 200}, on{0, 1, 1, 0};
  const dieselmpc::kpi::DriveKpi k = dieselmpc::kpi::drive_kpi(t, req, del, on);
  EXPECT_NEAR(k.torque_deficit_rms_Nm, std::sqrt(1e4 / 3.0), 1e-9);
  EXPECT_NEAR(k.smoke_limiter_active_s, 2.0, 1e-12);
  EXPECT_DOUBLE_EQ(k.duration_s, 3.0);
  // Window [1, 3]: integral 1e4 over 2 s.
  const auto w = dieselmpc::kpi::drive_kpi(t, req, del, {}, dieselmpc::kpi::Window{1, 3});
  EXPECT_NEAR(w.torque_deficit_rms_Nm, std::sqrt(1e4 / 2.0), 1e-9);
  EXPECT_EQ(w.smoke_limiter_active_s, 0.0);  // no flag: no limiter
  EXPECT_THROW(dieselmpc::kpi::drive_kpi(t, req, std::vector<double>{1, 2}, on), std::invalid_argument);
}

// Idle oscillation by hand, at 0.05 s: 300 samples; the speed at 600 rpm (its 2 % quantile) on samples 50..149 (a 100-sample
// phase) and 200..239 (40 samples: shorter than 60, not an idle phase), 900 rpm elsewhere. In the phase, after its
// first 20 samples (70..149, 80 idle samples), the command zigzags by ±1 on samples 100..115: moves at 100->101 ...
// 115->116 alternate in sign, reversals at k = 100..114 (15 of them, >= 10): 15 oscillating samples, 18.75 %.
TEST(IdleOscillation, ByHandPhasesReversalsAndThresholds) {
  V t, N, u;
  for (int i = 0; i < 300; ++i) {
    t.push_back(0.05 * i);
    N.push_back((i >= 50 && i < 150) || (i >= 200 && i < 240) ? 600 : 900);
    u.push_back(i >= 100 && i <= 116 ? 10.0 + ((i - 100) % 2 ? 1.0 : 0.0) : 10.0);
  }
  // The short phase chatters too: not idle, so not counted.
  for (int i = 200; i < 240; ++i) u[i] = 10.0 + (i % 2);
  const IdleOscillationKpi k = idle_oscillation(t, N, u);
  EXPECT_NEAR(k.idle_s, 80 * 0.05, 1e-9);
  EXPECT_NEAR(k.oscillating_pct, 100.0 * 15 / 80, 1e-12);
  // Moves exactly at the threshold do not count (strictly larger); with 16 reversals asked for, the 15 are no
  // sustained oscillation, with 15 they are.
  IdleOscillationOptions o;
  o.min_move = 1.0;
  EXPECT_EQ(idle_oscillation(t, N, u, o).oscillating_pct, 0.0);
  o = {};
  o.min_reversals = 16;
  EXPECT_EQ(idle_oscillation(t, N, u, o).oscillating_pct, 0.0);
  o.min_reversals = 15;
  EXPECT_NEAR(idle_oscillation(t, N, u, o).oscillating_pct, 18.75, 1e-12);
  // A window that starts after the phase: the least speed there is 600 rpm again only on the short phase: no idle.
  o = {};
  o.window = Window::after_warmup(8.0);
  const auto late = idle_oscillation(t, N, u, o);
  EXPECT_EQ(late.idle_s, 0.0);
  EXPECT_EQ(late.oscillating_pct, 0.0);
  // Bad input is named.
  EXPECT_THROW(idle_oscillation(t, N, V(299, 10.0)), std::invalid_argument);
  o.window = Window{20, 30};
  EXPECT_THROW(idle_oscillation(t, N, u, o), std::invalid_argument);
  o = {};
  o.idle_speed_quantile = 0.5;
  EXPECT_THROW(idle_oscillation(t, N, u, o), std::invalid_argument);
  o.idle_speed_quantile = std::nan("");
  EXPECT_THROW(idle_oscillation(t, N, u, o), std::invalid_argument);
}

// One dip below idle (the FTP's tip-out undershoot to 571.3 rpm, one sample) must not hide the idle phase: the
// least speed would put the band at 571-581 rpm, where no 3 s phase sits (idle_s 0); the 2 % quantile stays at
// 600 rpm and finds the same 80 idle samples and 15 oscillating reversals as without the dip. Two dips (1 % of the
// window) still leave it there; a quantile of 0 (the least speed) is the old definition and loses the phase.
TEST(IdleOscillation, DipBelowIdleDoesNotHideTheIdlePhase) {
  V t, N, u;
  for (int i = 0; i < 300; ++i) {
    t.push_back(0.05 * i);
    N.push_back(i >= 50 && i < 150 ? 600 : 900);
    u.push_back(i >= 100 && i <= 116 ? 10.0 + ((i - 100) % 2 ? 1.0 : 0.0) : 10.0);
  }
  N[170] = 571.3;
  const IdleOscillationKpi k = idle_oscillation(t, N, u);
  EXPECT_NEAR(k.idle_s, 80 * 0.05, 1e-9);
  EXPECT_NEAR(k.oscillating_pct, 100.0 * 15 / 80, 1e-12);
  N[260] = 580.0;
  EXPECT_NEAR(idle_oscillation(t, N, u).idle_s, 80 * 0.05, 1e-9);
  IdleOscillationOptions least;
  least.idle_speed_quantile = 0;
  EXPECT_EQ(idle_oscillation(t, N, u, least).idle_s, 0.0);
  // Samples just inside the band on either side of the idle speed are idle; one just outside ends the phase.
  N[60] = 590.0;
  N[61] = 610.0;
  EXPECT_NEAR(idle_oscillation(t, N, u).idle_s, 80 * 0.05, 1e-9);
  N[60] = 589.9;  // the phase is now 61..149: 89 samples, 69 after the skip
  EXPECT_NEAR(idle_oscillation(t, N, u).idle_s, 69 * 0.05, 1e-9);
}
