#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <limits>

#include "common.hpp"
#include "dieselmpc/dieselairpath/errors.hpp"
#include "dieselmpc/dieselairpath/steady_state.hpp"

namespace dieselmpc::airpath {
namespace {

TEST(AirpathSteadyState, MassEnergyAndOxygenBalances) {
  const Parameters& p = test::params();
  for (const Inputs& u : {Inputs{1500, 110, 80, 75}, Inputs{800, 200, 40, 30}, Inputs{2000, 20, 0, 100}}) {
    const Signals s = solve_steady_state(p, u).signals;
    EXPECT_NEAR(s.W_c + s.W_egr, s.W_ei, 1e-10 * s.W_ei);  // intake manifold
    EXPECT_NEAR(s.W_t + s.W_egr, s.W_eo, 1e-10 * s.W_eo);  // exhaust manifold
    EXPECT_NEAR(s.W_eo - s.W_ei, s.W_f, 1e-15);            // the cylinders add the fuel
    EXPECT_NEAR(s.W_t, s.W_c + s.W_f, 1e-10 * s.W_eo);     // the engine as a whole: air + fuel out
    EXPECT_NEAR(s.P_t_W, s.P_c_W, 1e-9 * s.P_c_W);         // turbo power
    // Oxygen: fresh air + EGR carry what the cylinders draw; the cylinders burn AFs*X_Oc per kg fuel; the
    // exhaust leaves with X_Oem = X_Oe.
    EXPECT_NEAR(p.X_Oc * s.W_c + s.X_Oem * s.W_egr, s.X_Oim * s.W_ei, 1e-10 * p.X_Oc * s.W_ei);
    if (s.lambda_O > 1) {
      EXPECT_NEAR(s.X_Oim * s.W_ei - p.AFs * p.X_Oc * s.W_f, s.X_Oem * s.W_eo, 1e-10 * p.X_Oc * s.W_ei);
      // Whole engine: O2 in with the air minus O2 burnt = O2 out through the turbine.
      EXPECT_NEAR(p.X_Oc * s.W_c - p.AFs * p.X_Oc * s.W_f, s.X_Oem * s.W_t, 1e-9 * p.X_Oc * s.W_ei);
    }
  }
}

TEST(AirpathSteadyState, ClosingTheVgtRaisesBothManifoldPressures) {
  const Parameters& p = test::params();
  for (double n : {800.0, 1200.0, 1500.0, 1900.0})
    for (double egr : {0.0, 40.0}) {
      const Signals open = solve_steady_state(p, Inputs{n, 120, egr, 80}).signals;
      const Signals closed = solve_steady_state(p, Inputs{n, 120, egr, 50}).signals;
      EXPECT_GT(closed.p_em_Pa, open.p_em_Pa) << n << " rpm, EGR " << egr;
      EXPECT_GT(closed.p_im_Pa, open.p_im_Pa) << n << " rpm, EGR " << egr;
    }
}

TEST(AirpathSteadyState, OpeningTheEgrRaisesEgrRateAndLowersLambda) {
  const Parameters& p = test::params();
  for (double n : {800.0, 1200.0, 1500.0, 1900.0})
    for (double vgt : {40.0, 70.0}) {
      const Signals shut = solve_steady_state(p, Inputs{n, 120, 10, vgt}).signals;
      const Signals open = solve_steady_state(p, Inputs{n, 120, 60, vgt}).signals;
      EXPECT_GT(open.x_egr, shut.x_egr) << n << " rpm, VGT " << vgt;
      EXPECT_LT(open.lambda_O, shut.lambda_O) << n << " rpm, VGT " << vgt;
      EXPECT_LT(open.X_Oim, shut.X_Oim) << n << " rpm, VGT " << vgt;
    }
}

// The whole operating range: every speed, fuel from 1 to 250 mg, all actuator corners and middles, with the
// generic start (no warm start). Converges to the tolerance, with physical values.
TEST(AirpathSteadyState, ConvergesOverTheWholeOperatingRange) {
  const Parameters& p = test::params();
  int points = 0, max_iterations = 0;
  for (double n = 500; n <= 2000; n += 150)
    for (double w : {1.0, 5.0, 25.0, 60.0, 110.0, 160.0, 210.0, 250.0})
      for (double egr : {0.0, 50.0, 100.0})
        for (double vgt : {20.0, 55.0, 100.0}) {
          const Inputs u{n, w, egr, vgt};
          SteadyStateResult ss;
          ASSERT_NO_THROW(ss = solve_steady_state(p, u)) << n << " rpm " << w << " mg EGR " << egr << " VGT " << vgt;
          ++points;
          max_iterations = std::max(max_iterations, ss.iterations);
          const Signals& s = ss.signals;
          EXPECT_LT(ss.residual_max, 1e-11);
          EXPECT_GT(s.p_im_Pa, 0.5 * p.p_amb);
          EXPECT_LT(s.p_em_Pa, 20 * p.p_amb);
          EXPECT_GE(s.X_Oim, 0);
          EXPECT_LE(s.X_Oim, p.X_Oc + 1e-12);
          EXPECT_TRUE(std::isfinite(s.M_e_Nm));
        }
  EXPECT_EQ(points, 11 * 8 * 9);
  RecordProperty("max_iterations", max_iterations);
}

TEST(AirpathSteadyState, WarmStartFromANeighbourNeedsFewerIterations) {
  const Parameters& p = test::params();
  const SteadyStateResult a = solve_steady_state(p, Inputs{1500, 110, 30, 60});
  SteadyStateOptions o;
  o.initial_guess = a.x;
  const SteadyStateResult warm = solve_steady_state(p, Inputs{1550, 115, 30, 60}, o);
  const SteadyStateResult cold = solve_steady_state(p, Inputs{1550, 115, 30, 60});
  EXPECT_LT(warm.iterations, cold.iterations);
  for (int i = 0; i < 5; ++i) EXPECT_NEAR(warm.x[i] / cold.x[i], 1.0, 1e-9);
}

TEST(AirpathSteadyState, InputsAreSaturatedLikeInTheDynamicModel) {
  const Parameters& p = test::params();
  const SteadyStateResult a = solve_steady_state(p, Inputs{2600, 400, 120, 5});
  const SteadyStateResult b = solve_steady_state(p, Inputs{2000, 250, 100, 20});
  for (int i = 0; i < kNumStates; ++i) EXPECT_DOUBLE_EQ(a.x[i], b.x[i]);
}

TEST(AirpathSteadyState, ErrorsAreClear) {
  const Parameters& p = test::params();
  EXPECT_THROW(solve_steady_state(p, Inputs{std::numeric_limits<double>::quiet_NaN(), 100, 0, 50}), InvalidInputError);
  SteadyStateOptions o;
  o.max_iterations = 2;
  try {
    solve_steady_state(p, Inputs{1500, 110, 80, 75}, o);
    FAIL() << "no exception";
  } catch (const SteadyStateError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("did not converge"), std::string::npos) << m;
    EXPECT_NE(m.find("N_e=1500 rpm"), std::string::npos) << m;
    EXPECT_NE(m.find("residual"), std::string::npos) << m;
  }
}

}  // namespace
}  // namespace dieselmpc::airpath
