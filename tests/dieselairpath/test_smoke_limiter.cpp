// The ECU smoke limiter (smoke_limiter.hpp): the map file, the air estimate and the fuel limit against hand
// calculations, the estimate against the plant's own lambda_O at steady state, and the smoke-limited steady
// state.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "common.hpp"
#include "dieselmpc/dieselairpath/errors.hpp"
#include "dieselmpc/dieselairpath/smoke_limiter.hpp"
#include "dieselmpc/dieselairpath/steady_state.hpp"

namespace dieselmpc::airpath {
namespace {

using test::params;
using test::resource;

const SmokeLimiterMap& shipped_map() {
  static const SmokeLimiterMap m = SmokeLimiterMap::load(resource("smoke_limiter.csv"));
  return m;
}

TEST(AirpathSmokeLimiter, MapIsLinearInSpeedAndClampedAtTheEnds) {
  const SmokeLimiterMap m = SmokeLimiterMap::parse("# c\nN_e_rpm,lambda_min\n500,1.2\n1200,1.2\n2000,1.25\n", "t.csv");
  EXPECT_DOUBLE_EQ(m.lambda_min(400), 1.2);
  EXPECT_DOUBLE_EQ(m.lambda_min(900), 1.2);
  EXPECT_DOUBLE_EQ(m.lambda_min(1600), 1.225);  // halfway between 1200 and 2000 rpm
  EXPECT_DOUBLE_EQ(m.lambda_min(2500), 1.25);
  EXPECT_THROW(m.lambda_min(NAN), InvalidInputError);
}

TEST(AirpathSmokeLimiter, ShippedMapStaysBelowTheFullLoadSmokeLimit) {
  // calibrate's full-load curve holds lambda_O >= 1.30 at steady state: a map above it would cut steady full load.
  for (double n = 500; n <= 2000; n += 50) {
    EXPECT_GT(shipped_map().lambda_min(n), 1.1) << n;
    EXPECT_LT(shipped_map().lambda_min(n), 1.30) << n;
  }
}

TEST(AirpathSmokeLimiter, MalformedMapsNameFileAndLine) {
  auto msg = [](const std::string& text) {
    try {
      SmokeLimiterMap::parse(text, "m.csv");
    } catch (const ResourceFileError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(msg("N_e,lambda\n500,1.2\n").find("m.csv:1: expected the column header"), std::string::npos);
  EXPECT_NE(msg("N_e_rpm,lambda_min\n500,1.2\n400,1.3\n").find("m.csv:3: N_e_rpm must be ascending"), std::string::npos);
  EXPECT_NE(msg("N_e_rpm,lambda_min\n500,0.95\n").find("m.csv:2: lambda_min must be in (1, 3]"), std::string::npos);
  EXPECT_NE(msg("N_e_rpm,lambda_min\n500,x\n").find("m.csv:2: lambda_min: 'x' is not a number"), std::string::npos);
  EXPECT_NE(msg("N_e_rpm,lambda_min\n500,1.2,3\n").find("m.csv:2: expected 2 columns"), std::string::npos);
  EXPECT_NE(msg("# only a comment\n").find("no column header"), std::string::npos);
  EXPECT_THROW(SmokeLimiterMap::load("/nonexistent/smoke.csv"), ResourceFileError);
}

// Hand calculation, EGR closed: at 1200 rpm and p_im 150 kPa the speed-density charge is
// eta_vol p_im N V_d/(120 R_a T_im) = 0.2104 kg/s < MAF 0.25 kg/s, so no EGR; then
// W_f = MAF/(lambda AFs) = 0.25/(1.2 * 14.57) = 0.014299 kg/s = W_f 120/(1e-6 N n_cyl) = 238.313 mg.
TEST(AirpathSmokeLimiter, FuelLimitWithoutEgrIsMafOverLambdaAfs) {
  const EcuMeasurement m{0.25, 150e3, 1200};
  EXPECT_NEAR(estimate_in_cylinder_lambda(params(), m, 100).W_ei_kg_s, 0.2103508589, 1e-9);
  EXPECT_EQ(estimate_in_cylinder_lambda(params(), m, 100).W_egr_kg_s, 0.0);
  EXPECT_NEAR(smoke_limited_fuel_mg(params(), m, 1.2), 238.3131244, 1e-6);
  EXPECT_NEAR(estimate_in_cylinder_lambda(params(), m, 238.3131244).lambda_O, 1.2, 1e-9);
}

// Hand calculation with EGR: 1500 rpm, p_im 200 kPa, MAF 0.30 kg/s: W_ei = 0.340778 kg/s, W_egr = 0.040778 kg/s;
// lambda_min 1.25: a = 1.25 * 14.57, b = (a - 1) MAF + W_egr AFs, c = MAF (MAF + W_egr),
// W_f = (-b + sqrt(b^2 + 4ac))/(2a) -> 224.7548 mg; at 100 mg the estimate is lambda 2.976824.
TEST(AirpathSmokeLimiter, FuelLimitWithEgrCountsTheOxygenOfTheEgrGas) {
  const EcuMeasurement m{0.30, 200e3, 1500};
  const EcuAirEstimate e = estimate_in_cylinder_lambda(params(), m, 100);
  EXPECT_NEAR(e.W_ei_kg_s, 0.3407782785, 1e-9);
  EXPECT_NEAR(e.W_egr_kg_s, 0.0407782785, 1e-9);
  EXPECT_NEAR(e.lambda_O, 2.976824329, 1e-8);
  EXPECT_NEAR(smoke_limited_fuel_mg(params(), m, 1.25), 224.7547775, 1e-6);
  // The fresh-air-only lambda would be lower: the EGR gas's own oxygen is what lets the ECU inject more.
  EXPECT_GT(smoke_limited_fuel_mg(params(), m, 1.25), 0.30 / (1.25 * 14.57) * 120 / (1e-6 * 1500 * 6));
}

TEST(AirpathSmokeLimiter, ApplyCutsOnlyAboveTheLimitAndReportsIt) {
  const EcuMeasurement m{0.25, 150e3, 1200};  // limit 238.31 mg at lambda_min(1200) = 1.2 of the shipped map
  const SmokeLimiterResult below = apply_smoke_limiter(params(), shipped_map(), m, 200);
  EXPECT_FALSE(below.active);
  EXPECT_EQ(below.injected_mg, 200);
  const SmokeLimiterResult above = apply_smoke_limiter(params(), shipped_map(), m, 250);
  EXPECT_TRUE(above.active);
  EXPECT_NEAR(above.injected_mg, 238.3131244, 1e-6);
  EXPECT_EQ(above.requested_mg, 250);
  EXPECT_THROW(apply_smoke_limiter(params(), shipped_map(), EcuMeasurement{NAN, 150e3, 1200}, 100), InvalidInputError);
  EXPECT_THROW(apply_smoke_limiter(params(), shipped_map(), EcuMeasurement{0.25, 150e3, 1200}, NAN), InvalidInputError);
}

// At steady state the quasi-steady EGR oxygen is exact, so the ECU's estimate from (MAF, p_im, N_e) equals the
// plant's lambda_O = W_ei X_Oim / (W_f AFs X_Oc), a second, independent formula (the model's O2 states).
TEST(AirpathSmokeLimiter, EstimateEqualsThePlantsLambdaAtSteadyState) {
  for (const Inputs& u : {Inputs{1500, 110, 80, 75}, Inputs{1500, 110, 80, 30}, Inputs{1800, 200, 50, 70},
                          Inputs{1200, 240, 0, 100}, Inputs{900, 60, 60, 40}}) {
    const SteadyStateResult ss = solve_steady_state(params(), u);
    const EcuAirEstimate e =
        estimate_in_cylinder_lambda(params(), EcuMeasurement{ss.signals.W_c, ss.signals.p_im_Pa, u.N_e_rpm}, u.w_inj_mg);
    EXPECT_NEAR(e.lambda_O, ss.signals.lambda_O, 1e-7 * ss.signals.lambda_O) << u.N_e_rpm << " " << u.w_inj_mg;
    EXPECT_NEAR(e.W_egr_kg_s, ss.signals.W_egr, 1e-8) << u.N_e_rpm << " " << u.w_inj_mg;
  }
}

// The intake-oxygen observer: its equilibrium is the plant's X_Oim at steady state (the same O2 balance), its
// limit there equals the quasi-steady one, and one sample is the exact solution of the linear mixing balance.
TEST(AirpathSmokeLimiter, ObserverEquilibriumIsThePlantsIntakeOxygen) {
  for (const Inputs& u : {Inputs{1500, 110, 80, 75}, Inputs{1500, 110, 80, 30}, Inputs{900, 60, 60, 40}}) {
    const SteadyStateResult ss = solve_steady_state(params(), u);
    const EcuMeasurement m{ss.signals.W_c, ss.signals.p_im_Pa, u.N_e_rpm};
    const double X = ecu_intake_o2_steady(params(), m, u.w_inj_mg);
    EXPECT_NEAR(X, ss.signals.X_Oim, 1e-9) << u.N_e_rpm << " " << u.u_vgt_pct;
    EXPECT_NEAR(ecu_intake_o2_step(params(), m, X, u.w_inj_mg, 0.01), X, 1e-12);
    // Same limit from the observer's X as from the quasi-steady quadratic at the limit's own fuel.
    const double w_qs = smoke_limited_fuel_mg(params(), m, 1.25);
    EXPECT_NEAR(smoke_limited_fuel_mg(params(), m, ecu_intake_o2_steady(params(), m, w_qs), 1.25), w_qs, 1e-6 * w_qs);
  }
}

// Hand calculation: EGR closed (MAF above the charge flow, no filling), so dX/dt = k MAF (X_Oc - X) with
// k = R_a T_im/(p_im V_im) = 287 * 300.6186 / (150e3 * 0.022) = 26.1447 1/(kg); from X = 0.2 after 0.01 s:
// X = 0.2314 + (0.2 - 0.2314) exp(-26.1447 * 0.25 * 0.01) = 0.2002050.
TEST(AirpathSmokeLimiter, ObserverStepIsTheExactMixingSolution) {
  const EcuMeasurement m{0.25, 150e3, 1200};
  const double k = 287 * 300.6186 / (150e3 * 0.022);
  EXPECT_NEAR(ecu_intake_o2_step(params(), m, 0.2, 100, 0.01), 0.2314 + (0.2 - 0.2314) * std::exp(-k * 0.25 * 0.01), 1e-12);
  EXPECT_NEAR(ecu_intake_o2_step(params(), m, 0.2, 100, 1e3), 0.2314, 1e-12);
  // The limit from the observed oxygen: W_ei X / (lambda_min AFs X_Oc), here 0.2103509 * 0.2 / (1.2 * 14.57 * 0.2314).
  const double W_f = 0.2103508589 * 0.2 / (1.2 * 14.57 * 0.2314);
  EXPECT_NEAR(smoke_limited_fuel_mg(params(), m, 0.2, 1.2), W_f * 120 / (1e-6 * 1200 * 6), 1e-6);
  // The manifold's filling counts as EGR: p_im rising by 100 kPa/s adds V_im/(R_a T_im) * 1e5 = 0.025499 kg/s.
  EcuMeasurement filling = m;
  filling.maf_kg_s = 0.20;
  filling.dp_im_dt_Pa_s = 1e5;
  EXPECT_NEAR(estimate_in_cylinder_lambda(params(), filling, 100).W_egr_kg_s,
              0.2103508589 - 0.20 + 0.022 / (287 * 300.6186) * 1e5, 1e-9);
}

TEST(AirpathSmokeLimiter, SmokeLimitedSteadyStateSitsAtLambdaMin) {
  // 1000 rpm, 230 mg, EGR closed, VGT open: lambda_O 1.09 unlimited (emissions-physics.md checkpoint table).
  const Inputs rich{1000, 230, 0, 100};
  EXPECT_NEAR(solve_steady_state(params(), rich).signals.lambda_O, 1.09, 0.01);
  const SmokeLimitedSteadyState s = solve_smoke_limited_steady_state(params(), shipped_map(), rich);
  EXPECT_TRUE(s.limiter.active);
  EXPECT_LT(s.injected.w_inj_mg, 230);
  EXPECT_NEAR(s.steady.signals.lambda_O, shipped_map().lambda_min(1000), 1e-6);
  EXPECT_NEAR(s.injected.w_inj_mg, s.limiter.limit_mg, 1e-6);
  // A lean point is untouched.
  const SmokeLimitedSteadyState lean = solve_smoke_limited_steady_state(params(), shipped_map(), Inputs{1500, 110, 0, 75});
  EXPECT_FALSE(lean.limiter.active);
  EXPECT_EQ(lean.injected.w_inj_mg, 110);
}

}  // namespace
}  // namespace dieselmpc::airpath
