// Offset-free tracking of the shipped closed loop against the real plant FMU with its default actuator
// dynamics (EGR 2nd order with overshoot, VGT lag, transport delays): a fuel step at the paper's step/ramp
// operating point for the baseline and an EMPC tuning, and a few more grid points. Tolerances: the plant's
// p_im and chi_egr within 1 kPa / 0.3 % of the adjusted targets after settling (the targets themselves
// span 100-300 kPa and 5-30 %), and the actuators at rest (no limit cycle).
#include <gtest/gtest.h>

#include <iostream>

#include "closed_loop_harness.hpp"

namespace st = dieselmpc::systems_test;

namespace {
constexpr double kPimTolKPa = 1.0, kChiTolPct = 0.3;
constexpr double kTravelTolPct = 2.0;  // Σ|Δu| over the 4 s window, per actuator

st::TrackingRun fuel_step(const std::string& tuning, double N, double w0, double w1, double stop_s = 20) {
  st::TrackingRun r;
  r.tuning = tuning;
  r.stop_s = stop_s;
  r.N_e_rpm = [N](double) { return N; };
  r.w_inj_trg_mg = [w0, w1](double t) { return t < 2 ? w0 : w1; };  // target step at 2 s
  return r;
}

void expect_offset_free(const st::TrackingFigures& f, const std::string& what) {
  std::cout << what << ": " << f.summary() << "\n";
  EXPECT_EQ(f.qp_not_optimal_samples, 0) << what;
  EXPECT_EQ(f.fallbacks, 0) << what;
  EXPECT_LT(f.p_im_max_err_kPa, kPimTolKPa) << what << ": " << f.summary();
  EXPECT_LT(f.chi_egr_max_err_pct, kChiTolPct) << what << ": " << f.summary();
  EXPECT_LT(f.u_egr_travel_pct, kTravelTolPct) << what << ": " << f.summary();
  EXPECT_LT(f.u_vgt_travel_pct, kTravelTolPct) << what << ": " << f.summary();
  EXPECT_EQ(f.airpath_limited_s, 0) << what << ": reachable targets must not drive an actuator to a limit";
}
}  // namespace

TEST(ClosedLoopTracking, BaselineFuelStepAtTheStepRampPointIsOffsetFree) {
  expect_offset_free(st::run_tracking(fuel_step("baseline", 1400, 80, 112)), "baseline 1400 rpm 80->112 mg");
}

TEST(ClosedLoopTracking, EmpcBFuelStepAtTheStepRampPointIsOffsetFree) {
  expect_offset_free(st::run_tracking(fuel_step("empc_b", 1400, 80, 112)), "EMPC-B 1400 rpm 80->112 mg");
}

TEST(ClosedLoopTracking, EmpcDWithTheSootLimitIsOffsetFreeAtTheStepRampPoint) {
  expect_offset_free(st::run_tracking(fuel_step("empc_d", 1400, 80, 112)), "EMPC-D 1400 rpm 80->112 mg");
}

// The soot limit's fuel authority released on the prediction (session 6) in the low-NOx-penalty tuning too. C settles
// more slowly than D (EGR travel 1.8 % in the 4 s window ending at 20 s, 0.2 % at 40 s; measured), so the window ends at 30 s.
TEST(ClosedLoopTracking, EmpcCWithTheSootLimitIsOffsetFreeAtTheStepRampPoint) {
  expect_offset_free(st::run_tracking(fuel_step("empc_c", 1400, 80, 112, 30)), "EMPC-C 1400 rpm 80->112 mg");
}

TEST(ClosedLoopTracking, BaselineIsOffsetFreeAcrossTheGrid) {
  // At 1000 rpm the turbo is slow and the airpath gain nearly singular: settled after about 20 s (measured on
  // the e4f0064 table), so the window there is 26-30 s.
  for (const auto& [N, w0, w1, stop] :
       {std::tuple{1000.0, 50.0, 70.0, 30.0}, {1700.0, 150.0, 170.0, 20.0}, {1850.0, 100.0, 130.0, 20.0}})
    expect_offset_free(st::run_tracking(fuel_step("baseline", N, w0, w1, stop)),
                       "baseline " + std::to_string(int(N)) + " rpm " + std::to_string(int(w0)) + "->" +
                           std::to_string(int(w1)) + " mg");
}
