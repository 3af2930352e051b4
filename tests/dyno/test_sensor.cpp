// Test-cell analyser model: exact delay + first-order lag against closed-form responses, sample-time
// invariance, seeded noise statistics, pointer-free save/restore, and errors.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "dieselmpc/emissionsphysics/errors.hpp"
#include "dieselmpc/dyno/sensors.hpp"

namespace ep = dieselmpc::emissionsphysics;
namespace dyno = dieselmpc::dyno;

namespace {
dyno::AnalyserSpec spec(double delay, double tau, dyno::InputHold hold = dyno::InputHold::linear) {
  dyno::AnalyserSpec s;
  s.transport_delay_s = delay;
  s.time_constant_s = tau;
  s.hold = hold;
  return s;
}
}  // namespace

TEST(EmissionsPhysicsSensor, StepResponseIsDelayedExponential) {
  // Zero-order hold: the sample at t = 1 s holds from 1 s on, so the analyser sees a clean step at 1.2 s.
  dyno::AnalyserDynamics a("NOx", spec(0.2, 0.35, dyno::InputHold::zero_order));
  a.initialize(0.0, 100.0);
  for (int k = 1; k <= 500; ++k) {
    const double t = 0.01 * k;
    const double y = a.update(t, t >= 1.0 - 1e-12 ? 400.0 : 100.0);
    const double expected = t <= 1.2 ? 100.0 : 100.0 + 300.0 * (1.0 - std::exp(-(t - 1.2) / 0.35));
    ASSERT_NEAR(y, expected, 1e-9) << "t " << t;
  }
}

TEST(EmissionsPhysicsSensor, RampResponseClosedForm) {
  // Input u = 50 t (t >= 0), delay d, lag tau: y = 50 (s - tau (1 - exp(-s/tau))), s = t - d > 0.
  const double d = 0.15, tau = 0.1;
  dyno::AnalyserDynamics a("opacity", spec(d, tau));
  a.initialize(0.0, 0.0);
  for (int k = 1; k <= 300; ++k) {
    const double t = 0.013 * k;  // a sample time that does not divide the delay
    const double y = a.update(t, 50.0 * t);
    const double s = t - d;
    const double expected = s <= 0 ? 0.0 : 50.0 * (s - tau * (1.0 - std::exp(-s / tau)));
    ASSERT_NEAR(y, expected, 1e-9) << "t " << t;
  }
}

TEST(EmissionsPhysicsSensor, SameReadingsForAnySampleTime) {
  // A piecewise-linear signal with corners on a 0.1 s grid, fed at 10 Hz, at 1 kHz and at irregular times:
  // the readings at common times agree to rounding.
  auto u = [](double t) {
    const double knots[] = {0, 300, 280, 900, 900, 150, 600, 620, 50, 400, 400};
    const int i = std::min(9, static_cast<int>(std::floor(t / 0.1)));
    const double w = t / 0.1 - i;
    return knots[i] + w * (knots[i + 1] - knots[i]);
  };
  dyno::AnalyserDynamics coarse("NOx", spec(0.2, 0.35)), fine("NOx", spec(0.2, 0.35)), odd("NOx", spec(0.2, 0.35));
  coarse.initialize(0, u(0));
  fine.initialize(0, u(0));
  odd.initialize(0, u(0));
  double t_odd = 0;
  for (int k = 1; k <= 10; ++k) {
    const double t = 0.1 * k;
    const double yc = coarse.update(t, u(t));
    for (int j = 1; j <= 100; ++j) fine.update(0.1 * (k - 1) + 0.001 * j, u(0.1 * (k - 1) + 0.001 * j));
    // irregular: two uneven steps inside, one landing on the grid time
    for (double f : {0.37, 0.81, 1.0}) {
      const double ti = 0.1 * (k - 1) + 0.1 * f;
      if (ti > t_odd) odd.update(ti, u(ti));
      t_odd = ti;
    }
    EXPECT_NEAR(fine.reading(), yc, 1e-9) << "t " << t;
    EXPECT_NEAR(odd.reading(), yc, 1e-9) << "t " << t;
  }
}

TEST(EmissionsPhysicsSensor, PureDelayWithoutLag) {
  dyno::AnalyserDynamics a("delay", spec(0.25, 0.0));
  a.initialize(0.0, 1.0);
  for (int k = 1; k <= 100; ++k) {
    const double t = 0.05 * k;
    const double y = a.update(t, 1.0 + 2.0 * t);
    EXPECT_NEAR(y, t <= 0.25 ? 1.0 : 1.0 + 2.0 * (t - 0.25), 1e-12) << "t " << t;
  }
}

TEST(EmissionsPhysicsSensor, HistoryStaysBounded) {
  dyno::AnalyserDynamics a("NOx", spec(0.2, 0.35));
  a.initialize(0.0, 0.0);
  for (int k = 1; k <= 20000; ++k) a.update(0.001 * k, std::sin(0.001 * k));
  EXPECT_LE(a.state().hist_t_s.size(), 202u);  // 0.2 s at 1 kHz, plus the bracketing samples
}

TEST(EmissionsPhysicsSensor, ErrorsNameTheProblem) {
  dyno::AnalyserDynamics a("NOx", spec(0.2, 0.35));
  EXPECT_THROW(a.update(0.1, 1.0), ep::UsageError);  // before initialize
  a.initialize(0.0, 1.0);
  a.update(1.0, 2.0);
  try {
    a.update(0.5, 2.0);
    ADD_FAILURE() << "time going backwards accepted";
  } catch (const ep::UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("backwards"), std::string::npos) << e.what();
  }
  try {
    a.update(1.1, std::numeric_limits<double>::quiet_NaN());
    ADD_FAILURE() << "NaN accepted";
  } catch (const ep::InvalidInputError& e) {
    EXPECT_NE(std::string(e.what()).find("NOx"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("t = 1.1 s"), std::string::npos) << e.what();
  }
  EXPECT_DOUBLE_EQ(a.update(1.0, 5.0), a.reading());  // same time: no change
  EXPECT_THROW(dyno::AnalyserDynamics("x", spec(-0.1, 0.3)), ep::InvalidParameterError);
  EXPECT_THROW(dyno::AnalyserDynamics("x", spec(0.1, std::numeric_limits<double>::infinity())),
               ep::InvalidParameterError);
}

TEST(EmissionsPhysicsSensor, NoiseIsSeededWithConfiguredLevel) {
  dyno::TestCellSensorsConfig cfg;
  cfg.seed = 7;
  dyno::TestCellSensors a(ep::Parameters{}, cfg), b(ep::Parameters{}, cfg);
  cfg.seed = 8;
  dyno::TestCellSensors c(ep::Parameters{}, cfg);
  a.initialize(0, 500, 20);
  b.initialize(0, 500, 20);
  c.initialize(0, 500, 20);
  const int n = 20000;
  double sum_n = 0, sum2_n = 0, sum_o = 0, sum2_o = 0;
  int differ = 0;
  const double opa_clean = ep::opacity_pct_from_soot_mg_m3(ep::Parameters{}, 20);
  for (int k = 1; k <= n; ++k) {
    const auto ra = a.update(0.1 * k, 500, 20);
    const auto rb = b.update(0.1 * k, 500, 20);
    const auto rc = c.update(0.1 * k, 500, 20);
    ASSERT_EQ(ra.NOx_ppm, rb.NOx_ppm);  // same seed, same numbers
    ASSERT_EQ(ra.opacity_pct, rb.opacity_pct);
    differ += ra.NOx_ppm != rc.NOx_ppm;
    ASSERT_NEAR(ra.NOx_ppm_clean, 500, 1e-9);
    ASSERT_NEAR(ra.opacity_pct_clean, opa_clean, 1e-9);
    ASSERT_NEAR(ra.soot_mg_m3, ep::soot_mg_m3_from_opacity_pct(ep::Parameters{}, ra.opacity_pct), 1e-9);
    const double en = ra.NOx_ppm - 500, eo = ra.opacity_pct - opa_clean;
    sum_n += en;
    sum2_n += en * en;
    sum_o += eo;
    sum2_o += eo * eo;
  }
  EXPECT_GT(differ, n - 10);
  // Defaults: NOx 3 ppm + 1 % -> 8 ppm; opacity 0.1 + 1 % of 6.64 % -> 0.1664 %. 20000 samples: the
  // standard error of a standard deviation is ~0.5 %, of the mean 0.7 % of sigma.
  const double sd_nox = 3.0 + 0.01 * 500, sd_opa = 0.1 + 0.01 * opa_clean;
  EXPECT_NEAR(std::sqrt(sum2_n / n), sd_nox, 0.03 * sd_nox);
  EXPECT_NEAR(sum_n / n, 0.0, 0.03 * sd_nox);
  EXPECT_NEAR(std::sqrt(sum2_o / n), sd_opa, 0.03 * sd_opa);
  EXPECT_NEAR(sum_o / n, 0.0, 0.03 * sd_opa);
}

TEST(EmissionsPhysicsSensor, GaussianSourceMoments) {
  dyno::GaussianNoise g(12345);
  const int n = 200000;
  double m1 = 0, m2 = 0, m4 = 0;
  int beyond3 = 0;
  for (int i = 0; i < n; ++i) {
    const double z = g.next();
    ASSERT_TRUE(std::isfinite(z));
    m1 += z;
    m2 += z * z;
    m4 += z * z * z * z;
    beyond3 += std::fabs(z) > 3;
  }
  EXPECT_NEAR(m1 / n, 0.0, 0.01);
  EXPECT_NEAR(m2 / n, 1.0, 0.01);
  EXPECT_NEAR(m4 / n, 3.0, 0.06);  // Gaussian kurtosis
  EXPECT_NEAR(beyond3 / double(n), 0.0027, 0.0006);
}

TEST(EmissionsPhysicsSensor, GaussianSourceIsSplitmix64BoxMuller) {
  // splitmix64 from state 0 outputs 0xe220a8397b1dcdaf, 0x6e789e6aa1b965f4 (the published reference
  // sequence); Box-Muller of their top 53 bits is -0.45275774021745807. A dataset generated with a seed is
  // reproducible only while this holds.
  dyno::GaussianNoise g(0);
  EXPECT_NEAR(g.next(), -0.45275774021745807, 1e-15);
  EXPECT_EQ(g.state(), 2 * 0x9E3779B97F4A7C15ULL);
}

TEST(EmissionsPhysicsSensor, OpacimeterLagsConcentrationNotOpacity) {
  // The chamber gas lags; the opacity is Beer-Lambert of the lagged concentration.
  dyno::TestCellSensorsConfig cfg;
  cfg.noise_enabled = false;
  cfg.smoke.hold = dyno::InputHold::zero_order;  // the step fed at 10 ms holds from 10 ms on
  const ep::Parameters P{};
  dyno::TestCellSensors s(P, cfg);
  s.initialize(0, 800, 5);
  dyno::TestCellReading r{};
  for (int k = 1; k <= 30; ++k) r = s.update(0.01 * k, 800, 400);
  const double C = 5 + 395 * (1 - std::exp(-(0.30 - 0.01 - 0.15) / 0.10));
  EXPECT_NEAR(r.soot_mg_m3_clean, C, 1e-9);
  EXPECT_NEAR(r.opacity_pct_clean, ep::opacity_pct_from_soot_mg_m3(P, C), 1e-9);
  EXPECT_EQ(r.opacity_pct, r.opacity_pct_clean);
  EXPECT_NEAR(r.soot_mg_m3, C, 1e-9);
  EXPECT_NEAR(r.NOx_ppm, 800, 1e-9);
}

TEST(EmissionsPhysicsSensor, SaveRestoreContinuesBitIdentically) {
  const ep::Parameters P{};
  dyno::TestCellSensorsConfig cfg;
  cfg.seed = 99;
  dyno::TestCellSensors a(P, cfg);
  a.initialize(0, 300, 10);
  auto nox = [](double t) { return 300 + 250 * std::sin(t); };
  auto soot = [](double t) { return 10 + 40 * std::fabs(std::cos(0.7 * t)); };
  for (int k = 1; k <= 123; ++k) a.update(0.05 * k, nox(0.05 * k), soot(0.05 * k));
  const std::vector<std::uint8_t> blob = a.save_state();
  std::vector<dyno::TestCellReading> cont;
  for (int k = 124; k <= 300; ++k) cont.push_back(a.update(0.05 * k, nox(0.05 * k), soot(0.05 * k)));

  dyno::TestCellSensors b(P, cfg);  // fresh instance, never initialized
  b.load_state(blob);
  for (int k = 124; k <= 300; ++k) {
    const auto r = b.update(0.05 * k, nox(0.05 * k), soot(0.05 * k));
    const auto& e = cont[static_cast<std::size_t>(k - 124)];
    ASSERT_EQ(r.NOx_ppm, e.NOx_ppm) << k;
    ASSERT_EQ(r.opacity_pct, e.opacity_pct) << k;
    ASSERT_EQ(r.soot_mg_m3, e.soot_mg_m3) << k;
    ASSERT_EQ(r.NOx_ppm_clean, e.NOx_ppm_clean) << k;
  }
  // Restoring rewinds the original too.
  a.load_state(blob);
  EXPECT_EQ(a.update(0.05 * 124, nox(0.05 * 124), soot(0.05 * 124)).NOx_ppm, cont[0].NOx_ppm);
}

TEST(EmissionsPhysicsSensor, RejectsForeignOrCorruptState) {
  const ep::Parameters P{};
  dyno::TestCellSensors a(P, {});
  a.initialize(0, 300, 10);
  a.update(0.1, 310, 11);
  std::vector<std::uint8_t> blob = a.save_state();

  dyno::TestCellSensors b(P, {});
  b.initialize(0, 1, 1);
  auto truncated = blob;
  truncated.resize(blob.size() - 5);
  EXPECT_THROW(b.load_state(truncated), ep::UsageError);
  auto bad_tag = blob;
  bad_tag[0] = 'X';
  EXPECT_THROW(b.load_state(bad_tag), ep::UsageError);
  auto trailing = blob;
  trailing.push_back(0);
  EXPECT_THROW(b.load_state(trailing), ep::UsageError);
  // The unchanged sensor still works after the rejected loads.
  EXPECT_NO_THROW(b.update(0.1, 1, 1));

  dyno::TestCellSensorsConfig other;
  other.nox.time_constant_s = 0.5;
  dyno::TestCellSensors c(P, other);
  try {
    c.load_state(blob);
    ADD_FAILURE() << "state of another configuration accepted";
  } catch (const ep::UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("NOx analyser"), std::string::npos) << e.what();
  }
}

TEST(EmissionsPhysicsSensor, ReadingsStayInAnalyserRange) {
  dyno::TestCellSensorsConfig cfg;
  cfg.nox.noise_abs = 50;  // large noise around zero gas
  cfg.smoke.noise_abs = 5;
  dyno::TestCellSensors s(ep::Parameters{}, cfg);
  s.initialize(0, 0, 0);
  for (int k = 1; k <= 2000; ++k) {
    const auto r = s.update(0.1 * k, 0, k % 2 ? 0 : 5000);
    ASSERT_GE(r.NOx_ppm, 0);
    ASSERT_GE(r.opacity_pct, 0);
    ASSERT_LE(r.opacity_pct, dyno::TestCellSensors::opacity_max_pct);
    ASSERT_TRUE(std::isfinite(r.soot_mg_m3));
  }
  EXPECT_THROW(s.update(300, -1, 0), ep::InvalidInputError);
  EXPECT_THROW(s.update(300, 1, std::numeric_limits<double>::infinity()), ep::InvalidInputError);
}
