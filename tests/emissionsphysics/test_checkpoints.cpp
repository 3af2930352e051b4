// The checkpoint table, sweeps and trend assertions of emissions-physics.md §B, on the plant's own steady
// states (dmpc_airpath_model's solver, full fixed-point temperature model), theta_soi -6 deg aTDC, 1500 bar.
// Tolerance: one unit of the last digit the table prints.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "dieselmpc/dieselairpath/steady_state.hpp"
#include "dieselmpc/emissionsphysics/interface_units.hpp"
#include "dieselmpc/emissionsphysics/model.hpp"
#include "plant_signals.hpp"

namespace ep = dieselmpc::emissionsphysics;
namespace ap = dieselmpc::airpath;
using ep::testing::from_plant;
using ep::testing::plant_parameters;

namespace {
const ep::Parameters kP{};

ap::Signals steady(double n_e, double u_delta, double u_egr, double u_vgt) {
  return ap::solve_steady_state(plant_parameters(), ap::Inputs{n_e, u_delta, u_egr, u_vgt}).signals;
}

struct Row {
  double n_e, u_delta, u_egr, u_vgt;
  double lambda, tol_lambda, x_egr, tol_x_egr, T_pk, NOx, soot, tol_soot, opacity;
};
// | n_e,u_d,u_egr,u_vgt | lambda_O | x_egr | T_pk [K] | NOx [ppm] | soot [mg/m3] | opacity [%] |
const Row kTable[] = {
    {1500, 110, 0, 75, 2.235, 0.001, 0, 0.001, 2707, 1000, 8.0, 0.1, 2.7},
    {1500, 110, 80, 75, 2.091, 0.001, 0.054, 0.001, 2659, 716, 11.1, 0.1, 3.7},
    {1500, 110, 80, 30, 2.27, 0.01, 0.259, 0.001, 2465, 164, 10.2, 0.1, 3.4},
    {1800, 200, 50, 70, 1.94, 0.01, 0.082, 0.001, 2627, 659, 38.7, 0.1, 12.5},
    {1200, 240, 0, 100, 1.28, 0.01, 0, 0.001, 2705, 1503, 132, 1.0, 36.5},
    {1000, 230, 0, 100, 1.09, 0.01, 0, 0.001, 2705, 1168, 432, 1.0, 77.4},
};
}  // namespace

class EmissionsPhysicsCheckpointTable : public ::testing::TestWithParam<Row> {};

TEST_P(EmissionsPhysicsCheckpointTable, MatchesPrintedValues) {
  const Row& r = GetParam();
  const ap::Signals s = steady(r.n_e, r.u_delta, r.u_egr, r.u_vgt);
  const ep::Outputs o = ep::evaluate(kP, from_plant(s));
  EXPECT_NEAR(s.lambda_O, r.lambda, r.tol_lambda);
  EXPECT_NEAR(s.x_egr, r.x_egr, r.tol_x_egr);
  EXPECT_NEAR(o.T_pk_K, r.T_pk, 1.0);
  EXPECT_NEAR(o.NOx_ppm, r.NOx, 1.0);
  EXPECT_NEAR(o.soot_mg_m3, r.soot, r.tol_soot);
  EXPECT_NEAR(o.opacity_pct, r.opacity, 0.1);
}

INSTANTIATE_TEST_SUITE_P(Table, EmissionsPhysicsCheckpointTable, ::testing::ValuesIn(kTable), [](const auto& info) {
  const Row& r = info.param;
  char name[64];
  std::snprintf(name, sizeof name, "n%d_fuel%d_egr%d_vgt%d", int(r.n_e), int(r.u_delta), int(r.u_egr), int(r.u_vgt));
  return std::string(name);
});

TEST(EmissionsPhysicsCheckpoints, ReferencePointCalibration) {
  // C_N and A_f are calibrated here: 1000 ppm and 8 mg/m^3 (to the doc's 6 and 6 significant digits).
  const ep::Outputs o = ep::evaluate(kP, from_plant(steady(1500, 110, 0, 75)));
  EXPECT_NEAR(o.NOx_ppm, 1000.0, 0.05);
  EXPECT_NEAR(o.soot_mg_m3, 8.0, 0.005);
}

TEST(EmissionsPhysicsCheckpoints, SoiSweepAtReference) {
  const ap::Signals s = steady(1500, 110, 0, 75);
  const double theta_soi[] = {-15, -12, -9, -6, -3, 0, 3};
  const double NOx[] = {1530, 1317, 1201, 1000, 730, 473, 277};
  double prev = 1e30;
  for (int i = 0; i < 7; ++i) {
    const ep::Outputs o = ep::evaluate(kP, from_plant(s, theta_soi[i]));
    EXPECT_NEAR(o.NOx_ppm, NOx[i], 1.0) << "theta_soi " << theta_soi[i];
    EXPECT_LT(o.NOx_ppm, prev) << "NOx must fall with retard (theta_soi " << theta_soi[i] << ")";
    prev = o.NOx_ppm;
  }
  // "~9 %/deg": the mean log slope over the sweep.
  const double slope = std::log(NOx[0] / NOx[6]) / 18.0;
  const ep::Outputs a = ep::evaluate(kP, from_plant(s, -15)), b = ep::evaluate(kP, from_plant(s, 3));
  EXPECT_NEAR(std::log(a.NOx_ppm / b.NOx_ppm) / 18.0, slope, 0.001);
  EXPECT_NEAR(slope, 0.09, 0.01);
}

TEST(EmissionsPhysicsCheckpoints, SoiFromPlantConventionAtInterface) {
  // soot/NOx at soi_main = 6 deg BTDC and p_rail = 150 MPa (the plant's interface units) equal the doc's
  // default theta_soi = -6 deg aTDC, 1500 bar.
  const ap::Signals s = steady(1500, 110, 0, 75);
  const ep::Outputs a = ep::evaluate(kP, from_plant(s, ep::units::theta_soi_deg_atdc_from_soi_main_deg_btdc(6.0),
                                                     ep::units::p_rail_bar_from_MPa(150.0)));
  EXPECT_NEAR(a.NOx_ppm, 1000.0, 0.05);
}

TEST(EmissionsPhysicsCheckpoints, RailPressureSweepAtReference) {
  const ap::Signals s = steady(1500, 110, 0, 75);
  const double p_rail[] = {800, 1200, 2000, 2500};
  const double NOx[] = {778, 915, 1122, 1227};
  const double soot[] = {15.0, 10.0, 6.0, 4.8};
  for (int i = 0; i < 4; ++i) {
    const ep::Outputs o = ep::evaluate(kP, from_plant(s, -6, p_rail[i]));
    EXPECT_NEAR(o.NOx_ppm, NOx[i], 1.0) << "p_rail " << p_rail[i];
    EXPECT_NEAR(o.soot_mg_m3, soot[i], 0.1) << "p_rail " << p_rail[i];
  }
}

// ---- trend assertions -------------------------------------------------------------------------------------

TEST(EmissionsPhysicsTrends, NoxFallsWithEgrRate) {
  // EGR valve opened in steps at 1500 rpm, 110 mg, VGT 50 %: x_egr rises, NOx falls.
  double prev_x = -1, prev_nox = 1e30;
  for (double u_egr : {0.0, 10.0, 20.0, 40.0, 60.0, 80.0}) {
    const ap::Signals s = steady(1500, 110, u_egr, 50);
    const ep::Outputs o = ep::evaluate(kP, from_plant(s));
    EXPECT_GE(s.x_egr, prev_x) << "u_egr " << u_egr;
    if (u_egr > 0) {
      EXPECT_GT(s.x_egr, prev_x) << "u_egr " << u_egr;
    }
    EXPECT_LT(o.NOx_ppm, prev_nox) << "u_egr " << u_egr << " x_egr " << s.x_egr;
    prev_x = s.x_egr;
    prev_nox = o.NOx_ppm;
  }
}

TEST(EmissionsPhysicsTrends, NoxRisesWithSoiAdvanceAtSeveralPoints) {
  for (const auto& q : {std::array<double, 4>{1500, 110, 0, 75}, {1800, 200, 50, 70}, {1000, 230, 0, 100},
                        {1500, 110, 80, 30}}) {
    const ap::Signals s = steady(q[0], q[1], q[2], q[3]);
    double prev = 0;
    for (double soi_btdc = -10; soi_btdc <= 25; soi_btdc += 1) {  // retarded -> advanced
      const double nox = ep::evaluate(kP, from_plant(s, -soi_btdc)).NOx_ppm;
      EXPECT_GT(nox, prev) << "n_e " << q[0] << " soi " << soi_btdc << " deg BTDC";
      prev = nox;
    }
  }
}

TEST(EmissionsPhysicsTrends, RailPressureRaisesNoxAndLowersSoot) {
  for (const auto& q : {std::array<double, 4>{1500, 110, 0, 75}, {1200, 240, 0, 100}, {1800, 200, 50, 70}}) {
    const ap::Signals s = steady(q[0], q[1], q[2], q[3]);
    double prev_nox = 0, prev_soot = 1e30;
    for (double p_rail = 500; p_rail <= 2500; p_rail += 250) {
      const ep::Outputs o = ep::evaluate(kP, from_plant(s, -6, p_rail));
      EXPECT_GT(o.NOx_ppm, prev_nox) << "p_rail " << p_rail;
      EXPECT_LT(o.soot_mg_m3, prev_soot) << "p_rail " << p_rail;
      prev_nox = o.NOx_ppm;
      prev_soot = o.soot_mg_m3;
    }
  }
}

TEST(EmissionsPhysicsTrends, SootRisesSteeplyAsLambdaApproachesOne) {
  // Fuel raised at 1000 rpm, EGR closed, VGT open: lambda_O falls towards 1; soot rises, ever faster.
  std::vector<double> lambda, soot;
  for (double u_delta = 150; u_delta <= 240; u_delta += 15) {
    const ap::Signals s = steady(1000, u_delta, 0, 100);
    lambda.push_back(s.lambda_O);
    soot.push_back(ep::evaluate(kP, from_plant(s)).soot_mg_m3);
  }
  ASSERT_LT(lambda.back(), 1.1);
  double prev_slope = 0;
  for (std::size_t i = 1; i < lambda.size(); ++i) {
    ASSERT_LT(lambda[i], lambda[i - 1]);
    const double slope = (soot[i] - soot[i - 1]) / (lambda[i - 1] - lambda[i]);  // mg/m^3 per unit of lambda drop
    EXPECT_GT(slope, prev_slope) << "lambda " << lambda[i];
    prev_slope = slope;
  }
  // Steep: soot near lambda 1.1 at least ten times the one at lambda ~1.6.
  EXPECT_GT(soot.back(), 10 * soot.front()) << "lambda " << lambda.front() << " -> " << lambda.back();
}

namespace {
// The VGT position that gives lambda_O = target at fixed (n_e, u_delta, u_egr): bisection on the plant's
// steady state over u_vgt in [50, 100] %, where lambda_O falls monotonically as the VGT opens.
ap::Signals steady_at_lambda(double n_e, double u_delta, double u_egr, double lambda_target) {
  double lo = 50, hi = 100;  // lambda(lo) > target > lambda(hi)
  if (!(steady(n_e, u_delta, u_egr, lo).lambda_O > lambda_target && steady(n_e, u_delta, u_egr, hi).lambda_O < lambda_target))
    ADD_FAILURE() << "lambda_O = " << lambda_target << " not bracketed by u_vgt in [50, 100] at u_egr " << u_egr;
  for (int it = 0; it < 60 && hi - lo > 1e-10; ++it) {
    const double mid = 0.5 * (lo + hi);
    (steady(n_e, u_delta, u_egr, mid).lambda_O > lambda_target ? lo : hi) = mid;
  }
  return steady(n_e, u_delta, u_egr, 0.5 * (lo + hi));
}
}  // namespace

TEST(EmissionsPhysicsTrends, SootRisesWithEgrRateAtFixedLambda) {
  // The NOx-soot trade-off: at fixed speed and fuel, open the EGR valve and close the VGT just enough to
  // hold lambda_O. More EGR at the same lambda gives less NOx and more soot: less O2 in the cylinder to burn
  // it, although the cooler flame forms less. (The checkpoint rows (1500,110,0,75) and (1500,110,80,30) are
  // this trade at lambda ~2.25.)
  for (double lambda : {2.1, 2.2}) {
    double prev_x = -1, prev_soot = 0, prev_nox = 1e30;
    for (double u_egr : {0.0, 20.0, 40.0, 60.0, 80.0}) {
      const ap::Signals s = steady_at_lambda(1500, 110, u_egr, lambda);
      ASSERT_NEAR(s.lambda_O, lambda, 1e-6);
      const ep::Outputs o = ep::evaluate(kP, from_plant(s));
      EXPECT_GT(s.x_egr, prev_x);
      EXPECT_GT(o.soot_mg_m3, prev_soot) << "lambda " << lambda << " u_egr " << u_egr << " x_egr " << s.x_egr;
      EXPECT_LT(o.NOx_ppm, prev_nox) << "lambda " << lambda << " u_egr " << u_egr;
      prev_x = s.x_egr;
      prev_soot = o.soot_mg_m3;
      prev_nox = o.NOx_ppm;
    }
  }
}

TEST(EmissionsPhysicsTrends, SootRisesWithDilutionAtFixedLambdaAndFuel) {
  // The same partial derivative at the formula level: only the intake O2 (EGR dilution) changes.
  const ep::Inputs base = from_plant(steady(1500, 110, 0, 75));
  double prev = 0;
  for (double X_Oim = 0.2314; X_Oim >= 0.17; X_Oim -= 0.01) {
    ep::Inputs in = base;
    in.X_Oim = X_Oim;
    const double soot = ep::evaluate(kP, in).soot_mg_m3;
    EXPECT_GT(soot, prev) << "X_Oim " << X_Oim;
    prev = soot;
  }
}
