// Formula-level tests of emissions-physics.md §B against hand calculations and an independent second
// implementation (plain Python, written from the doc; its numbers are the literals below), plus input
// validation and the unit conversions.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "dieselmpc/emissionsphysics/errors.hpp"
#include "dieselmpc/emissionsphysics/interface_units.hpp"
#include "dieselmpc/emissionsphysics/model.hpp"

namespace ep = dieselmpc::emissionsphysics;

namespace {
const ep::Parameters kP{};

ep::Inputs reference_like() {
  // Close to the plant's steady state at (1500 rpm, 110 mg, u_egr 0, u_vgt 75).
  ep::Inputs in;
  in.p_im_Pa = 155820.0;
  in.T_1_K = 313.79;
  in.x_r = 0.0266;
  in.X_Oim = 0.2314;
  in.X_Oe = 0.1203;
  in.lambda_O = 2.2349;
  in.W_eo_kg_s = 0.2769;
  in.n_e_rpm = 1500;
  in.u_delta_mg = 110;
  in.theta_soi_deg_atdc = -6;
  in.p_rail_bar = 1500;
  return in;
}

void expect_rel(double actual, double expected, double rel, const char* what) {
  EXPECT_NEAR(actual, expected, rel * std::fabs(expected) + 1e-300) << what;
}
}  // namespace

TEST(EmissionsPhysicsFormulas, SliderCrankVolumeHandValues) {
  // V/V_c = 1 + (r_c-1)/2 [R_l + 1 - cos(theta) - sqrt(R_l^2 - sin^2(theta))]
  EXPECT_DOUBLE_EQ(ep::volume_ratio(0, 17, 3.5), 1.0);     // TDC: clearance volume
  EXPECT_NEAR(ep::volume_ratio(180, 17, 3.5), 17.0, 1e-12);  // BDC: r_c
  // 90 deg: 1 + 8 (4.5 - sqrt(11.25)) = 10.1671842700
  EXPECT_NEAR(ep::volume_ratio(90, 17, 3.5), 1 + 8 * (4.5 - std::sqrt(11.25)), 1e-12);
  EXPECT_NEAR(ep::volume_ratio(90, 17, 3.5), 10.16718427, 1e-8);
  // 4 deg (theta50 of the reference point): cos = 0.99756405, sin^2 = 0.00486596
  EXPECT_NEAR(ep::volume_ratio(4, 17, 3.5), 1.0250492539, 1e-9);
  EXPECT_NEAR(ep::volume_ratio(-2, 17, 3.5), 1.0062653897, 1e-9);
  // Symmetric about TDC, increasing away from it.
  for (double th : {1.0, 5.0, 20.0, 60.0}) {
    EXPECT_DOUBLE_EQ(ep::volume_ratio(-th, 17, 3.5), ep::volume_ratio(th, 17, 3.5));
    EXPECT_LT(ep::volume_ratio(th, 17, 3.5), ep::volume_ratio(th + 1, 17, 3.5));
  }
}

TEST(EmissionsPhysicsFormulas, FlameRiseHandValues) {
  // Undiluted charge: q_HV / (c_pb (1 + AFs)) = 42.9e6 / (1450 * 15.57) = 1900.2060 K.
  EXPECT_NEAR(ep::stoichiometric_flame_rise_K(kP, kP.X_Oc), 1900.20597, 1e-4);
  EXPECT_NEAR(ep::stoichiometric_flame_rise_K(kP, 0.2285), 1877.90334, 1e-4);
  EXPECT_DOUBLE_EQ(ep::stoichiometric_flame_rise_K(kP, 0.0), 0.0);  // no O2, no flame
  // EGR dilution (less O2) lowers the flame rise.
  double prev = 0;
  for (double X = 0.05; X <= 0.2314; X += 0.01) {
    const double dT = ep::stoichiometric_flame_rise_K(kP, X);
    EXPECT_GT(dT, prev);
    prev = dT;
  }
}

TEST(EmissionsPhysicsFormulas, PeakTemperatureBothBranchesAndContinuity) {
  // theta50 >= 0: burn at TDC, expand: (850 + 1900) (1/1.02504925)^0.25 = 2733.0433 K
  EXPECT_NEAR(ep::peak_temperature_K(kP, 850, 1900, 4), 2733.04329, 1e-4);
  // theta50 < 0: burn at theta50 at the charge temperature there, compress to TDC:
  // (850 (1/1.00626539)^0.35 + 1900) 1.00626539^0.25 = 2752.4384 K
  EXPECT_NEAR(ep::peak_temperature_K(kP, 850, 1900, -2), 2752.43836, 1e-4);
  // Both branches give T_tdc + dT_st at theta50 = 0 and meet continuously there.
  EXPECT_DOUBLE_EQ(ep::peak_temperature_K(kP, 850, 1900, 0), 2750.0);
  EXPECT_NEAR(ep::peak_temperature_K(kP, 850, 1900, -1e-7), 2750.0, 1e-6);
  EXPECT_NEAR(ep::peak_temperature_K(kP, 850, 1900, 1e-7), 2750.0, 1e-6);
  // The peak is the highest for combustion slightly before TDC and falls with retard.
  EXPECT_GT(ep::peak_temperature_K(kP, 850, 1900, -2), ep::peak_temperature_K(kP, 850, 1900, 0));
  EXPECT_GT(ep::peak_temperature_K(kP, 850, 1900, 4), ep::peak_temperature_K(kP, 850, 1900, 10));
}

TEST(EmissionsPhysicsFormulas, OpacityBeerLambertAndInverse) {
  // N = 100 (1 - exp(-8 m^2/g * 8e-3 g/m^3 * 0.43 m)) = 2.7144775 %
  EXPECT_NEAR(ep::opacity_pct_from_soot_mg_m3(kP, 8.0), 2.71447747, 1e-7);
  EXPECT_NEAR(ep::opacity_pct_from_soot_mg_m3(kP, 432.0), 77.3742150, 1e-6);
  EXPECT_DOUBLE_EQ(ep::opacity_pct_from_soot_mg_m3(kP, 0.0), 0.0);
  for (double C : {0.0, 0.5, 8.0, 132.0, 432.0, 1500.0})
    EXPECT_NEAR(ep::soot_mg_m3_from_opacity_pct(kP, ep::opacity_pct_from_soot_mg_m3(kP, C)), C, 1e-9 * (1 + C));
  EXPECT_THROW(ep::soot_mg_m3_from_opacity_pct(kP, 100.0), ep::InvalidInputError);
  EXPECT_THROW(ep::soot_mg_m3_from_opacity_pct(kP, -1.0), ep::InvalidInputError);
}

TEST(EmissionsPhysicsFormulas, InterfaceUnitConversions) {
  namespace u = ep::units;
  // The doc's default -6 deg aTDC is the plant's soi_main = 6 deg BTDC.
  static_assert(u::theta_soi_deg_atdc_from_soi_main_deg_btdc(6.0) == -6.0);
  static_assert(u::soi_main_deg_btdc_from_theta_soi_deg_atdc(-6.0) == 6.0);
  // 1500 bar = 150 MPa.
  static_assert(u::p_rail_bar_from_MPa(150.0) == 1500.0);
  EXPECT_DOUBLE_EQ(u::p_rail_MPa_from_bar(1500.0), 150.0);
  EXPECT_DOUBLE_EQ(u::Pa_from_kPa(155.82), 155820.0);
  EXPECT_DOUBLE_EQ(u::kPa_from_Pa(155820.0), 155.82);
  EXPECT_DOUBLE_EQ(u::kg_s_from_g_s(276.9), 0.2769);
  EXPECT_DOUBLE_EQ(u::g_s_from_kg_s(0.2769), 276.9);
  EXPECT_DOUBLE_EQ(u::crank_deg_per_s_from_rpm(1500), 9000.0);
}

// The whole chain against the second implementation, four inputs that together reach every branch.
struct SecondImplCase {
  const char* name;
  ep::Inputs in;
  double X_Ocyl, T_tdc, p_tdc_Pa, dT, theta50, T_pk, tau_res, NOx, S_f, eps, tau_ox, eta_ox, m_s, C, N;
};

class EmissionsPhysicsSecondImplementation : public ::testing::TestWithParam<SecondImplCase> {};

TEST_P(EmissionsPhysicsSecondImplementation, AllIntermediateSignals) {
  const auto& c = GetParam();
  const ep::Outputs o = ep::evaluate(kP, c.in);
  const double r = 1e-9;
  expect_rel(o.X_Ocyl, c.X_Ocyl, r, "X_Ocyl");
  expect_rel(o.T_tdc_K, c.T_tdc, r, "T_tdc");
  expect_rel(o.p_tdc_Pa, c.p_tdc_Pa, r, "p_tdc");
  expect_rel(o.dT_st_K, c.dT, r, "dT_st");
  expect_rel(o.theta50_deg_atdc, c.theta50, r, "theta50");
  expect_rel(o.T_pk_K, c.T_pk, r, "T_pk");
  expect_rel(o.tau_res_s, c.tau_res, r, "tau_res");
  expect_rel(o.NOx_ppm, c.NOx, r, "NOx");
  expect_rel(o.S_f, c.S_f, r, "S_f");
  expect_rel(o.excess_O2, c.eps, r, "eps");
  expect_rel(o.tau_ox_s, c.tau_ox, r, "tau_ox");
  expect_rel(o.eta_ox, c.eta_ox, r, "eta_ox");
  expect_rel(o.m_s_mg, c.m_s, r, "m_s");
  expect_rel(o.soot_mg_m3, c.C, r, "soot_mg_m3");
  expect_rel(o.opacity_pct, c.N, r, "opacity");
  EXPECT_NEAR(o.extinction_1_m, 8.0 * c.C * 1e-3, 1e-12 * (1 + c.C));
}

INSTANTIATE_TEST_SUITE_P(
    Cases, EmissionsPhysicsSecondImplementation,
    ::testing::Values(
        // theta50 = 4 (>= 0 branch), reference-like.
        SecondImplCase{"late_reference", {155820.0, 313.79, 0.0266, 0.2314, 0.1203, 2.2349, 0.2769, 1500, 110, -6, 1500},
                       0.22844474, 845.8555858917713, 7140510.200108828, 1877.4780129055514, 4, 2706.541313500898,
                       0.0044444444444444444, 994.5917304391193, 90.8327804600877, 0.5454959157303177,
                       0.0044444444444444444, 0.9858050376683596, 0.02464510692213321, 8.010327276966375,
                       2.7179335623754075},
        // theta50 = -4 (< 0 branch), heavy EGR, low rail pressure.
        SecondImplCase{"early_egr", {184986.0, 314.64, 0.0312, 0.1997, 0.1090, 2.2720, 0.3247, 1500, 110, -14, 1100},
                       0.19687016, 848.1468547276422, 8477053.137449183, 1632.2983011700344, -4, 2488.4767011266567,
                       0.005333333333333333, 211.2157452818237, 110.075754016759, 0.47631616857584574,
                       0.0044444444444444444, 0.9756510393682336, 0.05123018808619689, 14.199928942894118,
                       4.767389498644881},
        // lambda_O < 1: no post-flame O2, no NOx, no soot oxidation.
        SecondImplCase{"rich", {150000.0, 320.0, 0.02, 0.2314, 0.0, 0.95, 0.25, 1200, 200, -4, 1800}, 0.226772,
                       862.5953264456062, 6873806.507613428, 1864.5969619691762, 6, 2690.093830475372,
                       0.005277777777777778, 0.0, 133.12431281451927, 0.0, 0.005555555555555556, 0.0,
                       2.5445514275680026, 732.8308111395847, 91.9615828198607},
        // theta50 = 22: the oxidation window shortens (theta50 > 8).
        SecondImplCase{"retarded", {120000.0, 310.0, 0.03, 0.2200, 0.1000, 1.6, 0.15, 1000, 150, 12, 900}, 0.2164,
                       835.639222494181, 5499045.206090742, 1784.4585248560004, 22, 2280.185623244496,
                       0.0036666666666666666, 18.596220275526434, 117.27717362784416, 0.3506914433880726,
                       0.004333333333333333, 0.9305402914049326, 0.15570419076642594, 62.281676306570375,
                       19.285259265526822}),
    [](const auto& info) { return std::string(info.param.name); });

// Monotonic trends of each term, at the formula level (all other inputs fixed).
TEST(EmissionsPhysicsFormulas, TermTrends) {
  const ep::Inputs base = reference_like();
  auto eval = [](ep::Inputs in) { return ep::evaluate(kP, in); };
  {  // Rail pressure: NOx up as p^0.4, soot down as 1/p.
    ep::Inputs a = base, b = base;
    b.p_rail_bar = 2 * a.p_rail_bar / 1.5;
    a.p_rail_bar = a.p_rail_bar / 1.5;
    EXPECT_NEAR(eval(b).NOx_ppm / eval(a).NOx_ppm, std::pow(2.0, 0.4), 1e-12);
    EXPECT_NEAR(eval(b).m_s_mg / eval(a).m_s_mg, 0.5, 1e-12);
  }
  {  // Intake O2 (EGR dilution) down: flame rise, T_pk, NOx down; soot oxidation down.
    ep::Inputs a = base, b = base;
    b.X_Oim = 0.20;
    EXPECT_LT(eval(b).dT_st_K, eval(a).dT_st_K);
    EXPECT_LT(eval(b).T_pk_K, eval(a).T_pk_K);
    EXPECT_LT(eval(b).NOx_ppm, eval(a).NOx_ppm);
    EXPECT_LT(eval(b).eta_ox, eval(a).eta_ox);
  }
  {  // Charge temperature up: T_pk and NOx up.
    ep::Inputs a = base, b = base;
    b.T_1_K += 20;
    EXPECT_GT(eval(b).T_pk_K, eval(a).T_pk_K);
    EXPECT_GT(eval(b).NOx_ppm, eval(a).NOx_ppm);
  }
  {  // Fuel up at fixed lambda: soot formation proportional to fuel.
    ep::Inputs a = base, b = base;
    b.u_delta_mg = 2 * a.u_delta_mg;
    EXPECT_NEAR(eval(b).S_f / eval(a).S_f, 2.0, 1e-12);
  }
  {  // Intake pressure up: sqrt(p_tdc) in NOx and soot formation.
    ep::Inputs a = base, b = base;
    b.p_im_Pa = 4 * a.p_im_Pa;
    EXPECT_NEAR(eval(b).NOx_ppm / eval(a).NOx_ppm, 2.0, 1e-12);
    EXPECT_NEAR(eval(b).S_f / eval(a).S_f, 2.0, 1e-12);
  }
  {  // NOx lambda factor (1/l) sqrt(1 - 1/l) peaks at lambda = 1.5 and vanishes at 1.
    ep::Inputs in = base;
    in.lambda_O = 1.5;
    const double peak = eval(in).NOx_ppm;
    for (double l : {1.0, 1.2, 1.4, 1.6, 2.0, 3.0}) {
      in.lambda_O = l;
      EXPECT_LT(eval(in).NOx_ppm, peak) << "lambda " << l;
    }
    in.lambda_O = 1.0;
    EXPECT_EQ(eval(in).NOx_ppm, 0.0);
    EXPECT_EQ(eval(in).eta_ox, 0.0);
  }
  {  // Speed up: shorter residence and oxidation times.
    ep::Inputs a = base, b = base;
    b.n_e_rpm = 2 * a.n_e_rpm;
    EXPECT_NEAR(eval(b).tau_res_s, 0.5 * eval(a).tau_res_s, 1e-15);
    EXPECT_NEAR(eval(b).tau_ox_s, 0.5 * eval(a).tau_ox_s, 1e-15);
  }
  {  // tau_res floor: 10 crank deg once theta50 > 34.
    ep::Inputs in = base;
    in.theta_soi_deg_atdc = 20;  // theta50 = 30 -> 14 deg
    EXPECT_NEAR(eval(in).tau_res_s, 14.0 / 9000.0, 1e-15);
    ep::Parameters p = kP;
    p.burn_to_50_deg = 20;  // theta50 = 42 -> floor 10 deg
    p.tau_ox_window_deg = 60;
    EXPECT_NEAR(ep::evaluate(p, in).tau_res_s, 10.0 / 9000.0, 1e-15);
  }
}

TEST(EmissionsPhysicsFormulas, RejectsBadInputsNamingThem) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  struct Bad {
    const char* name;
    double ep::Inputs::*field;
    double value;
  };
  const Bad bad[] = {
      {"p_im", &ep::Inputs::p_im_Pa, nan},         {"p_im", &ep::Inputs::p_im_Pa, -1.0},
      {"T_1", &ep::Inputs::T_1_K, inf},             {"T_1", &ep::Inputs::T_1_K, 50.0},
      {"x_r", &ep::Inputs::x_r, 1.5},               {"X_Oim", &ep::Inputs::X_Oim, -0.1},
      {"X_Oe", &ep::Inputs::X_Oe, nan},             {"lambda_O", &ep::Inputs::lambda_O, 0.0},
      {"lambda_O", &ep::Inputs::lambda_O, nan},     {"W_eo", &ep::Inputs::W_eo_kg_s, 0.0},
      {"n_e", &ep::Inputs::n_e_rpm, 0.0},           {"n_e", &ep::Inputs::n_e_rpm, nan},
      {"u_delta", &ep::Inputs::u_delta_mg, -5.0},   {"theta_soi", &ep::Inputs::theta_soi_deg_atdc, 40.0},
      {"theta_soi", &ep::Inputs::theta_soi_deg_atdc, nan}, {"p_rail", &ep::Inputs::p_rail_bar, 0.0},
      {"p_rail", &ep::Inputs::p_rail_bar, -inf},
  };
  for (const auto& b : bad) {
    ep::Inputs in = reference_like();
    in.*b.field = b.value;
    try {
      ep::evaluate(kP, in, "t = 1.5 s");
      ADD_FAILURE() << b.name << " = " << b.value << " accepted";
    } catch (const ep::InvalidInputError& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find(std::string("'") + b.name + "'"), std::string::npos) << msg;
      EXPECT_NE(msg.find("t = 1.5 s"), std::string::npos) << msg;
    }
  }
  EXPECT_NO_THROW(ep::evaluate(kP, reference_like()));
}

TEST(EmissionsPhysicsFormulas, RejectsBadParameters) {
  EXPECT_NO_THROW(ep::validate(kP));
  ep::Parameters p = kP;
  p.r_c = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(ep::validate(p), ep::InvalidParameterError);
  p = kP;
  p.c_pb_J_kgK = 0;
  try {
    ep::validate(p);
    ADD_FAILURE() << "c_pb = 0 accepted";
  } catch (const ep::InvalidParameterError& e) {
    EXPECT_NE(std::string(e.what()).find("c_pb_J_kgK"), std::string::npos) << e.what();
  }
  p = kP;
  p.tau_ox_window_deg = 10;  // would close the oxidation window inside the SOI range
  EXPECT_THROW(ep::validate(p), ep::InvalidParameterError);
  p = kP;
  p.R_l = 0.9;
  EXPECT_THROW(ep::validate(p), ep::InvalidParameterError);
}
