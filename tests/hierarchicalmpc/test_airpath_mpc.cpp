// Airpath MPC: offset-free tracking with plant/model mismatch, actuator limits and rates in closed loop,
// KKT of both QPs, fallbacks, save/restore.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "dieselmpc/hierarchicalmpc/airpath_mpc.hpp"
#include "qp_reference.hpp"
#include "synthetic_lpv.hpp"

namespace dieselmpc::hierarchicalmpc {
namespace {

struct LoopResult {
  Eigen::Vector2d final_error = Eigen::Vector2d::Zero();
  double max_limit_violation = 0, max_rate_violation = 0;
  int failures = 0;
  int at_limit = 0, at_rate = 0;  // samples where a position or a rate limit binds
  int limit_not_flagged = 0;        // ... and AirpathOutput::at_limit does not say so
  bool final_at_limit_flag = false;
};

// Steps the targets at k = 0 and k = 120 on a plant with B·gain and an additive disturbance.
LoopResult closed_loop(const LpvTable& t, AirpathMpcParameters p, const Eigen::Matrix2d& gain, const Eigen::Vector2d& offset,
                const Eigen::Vector2d& step1, const Eigen::Vector2d& step2, int steps = 240) {
  AirpathMpc mpc(p);
  test::AirpathPlant plant{&t, gain, offset};
  const double N_e = 1500, w = 60;
  plant.z = t.airpath_at(N_e, w).z_ss;
  const Eigen::Vector2d base(test::synthetic_p_im_kPa(N_e, w), test::synthetic_chi_egr_pct(N_e, w));
  LoopResult r;
  Eigen::Vector2d v_prev = t.airpath_at(N_e, w).v_ss, ref = base;
  for (int k = 0; k < steps; ++k) {
    ref = base + (k < 120 ? step1 : step2);
    AirpathInput in{N_e, w, ref[0], ref[1], plant.z[0], plant.z[1]};
    const AirpathOutput o = mpc.step(t, in);
    r.failures += o.ff_fallback || o.fb_fallback;
    const Eigen::Vector2d v(o.u_egr_pct, o.u_vgt_pct);
    const auto& L = p.limits;
    r.max_limit_violation = std::max({r.max_limit_violation, L.egr_min_pct - v[0], v[0] - L.egr_max_pct,
                                      L.vgt_min_pct - v[1], v[1] - L.vgt_max_pct});
    const bool binds = (v - L.min()).cwiseAbs().minCoeff() < 1e-6 || (v - L.max()).cwiseAbs().minCoeff() < 1e-6;
    r.at_limit += binds;
    r.limit_not_flagged += binds && !o.at_limit;
    r.final_at_limit_flag = o.at_limit;
    if (k > 0) {
      const Eigen::Vector2d rate = (v - v_prev).cwiseAbs().cwiseQuotient(L.rate() * p.sample_time_s);
      r.max_rate_violation = std::max(r.max_rate_violation, rate.maxCoeff() - 1.0);
      r.at_rate += rate.maxCoeff() > 1.0 - 1e-6;
    }
    v_prev = v;
    plant.step(N_e, w, v);
  }
  r.final_error = plant.z - ref;
  return r;
}

TEST(AirpathMpc, FeedbackGivesOffsetFreeTrackingUnderModelMismatch) {
  const LpvTable t = test::synthetic_table();
  Eigen::Matrix2d gain;
  gain << 0.7, 0.1, -0.1, 1.25;  // actuator effectiveness off by 25-30 % and cross-coupled
  const Eigen::Vector2d offset(0.4, -0.15);  // constant disturbance, kPa and % per step
  const Eigen::Vector2d step1(8.0, -2.0), step2(-5.0, 3.0);
  AirpathMpcParameters p;
  const LoopResult with_fb = closed_loop(t, p, gain, offset, step1, step2);
  EXPECT_EQ(with_fb.failures, 0);
  EXPECT_LT(std::abs(with_fb.final_error[0]), 0.05) << with_fb.final_error.transpose();
  EXPECT_LT(std::abs(with_fb.final_error[1]), 0.01) << with_fb.final_error.transpose();
  EXPECT_FALSE(with_fb.final_at_limit_flag);  // reachable targets: no actuator at a limit
  // Without feedback the same mismatch leaves a steady-state error: the test above can fail.
  p.feedback_enabled = false;
  const LoopResult ff_only = closed_loop(t, p, gain, offset, step1, step2);
  EXPECT_GT(ff_only.final_error.cwiseAbs().maxCoeff(), 0.5) << ff_only.final_error.transpose();
  std::printf("final error with FB (%.2e kPa, %.2e %%), FF only (%.2f kPa, %.2f %%)\n", with_fb.final_error[0],
              with_fb.final_error[1], ff_only.final_error[0], ff_only.final_error[1]);
}

TEST(AirpathMpc, FeedforwardAloneTracksAnExactModel) {
  const LpvTable t = test::synthetic_table();
  AirpathMpcParameters p;
  p.feedback_enabled = false;
  const LoopResult r = closed_loop(t, p, Eigen::Matrix2d::Identity(), Eigen::Vector2d::Zero(), {6.0, -1.5}, {-4.0, 2.0});
  EXPECT_EQ(r.failures, 0);
  EXPECT_LT(r.final_error.cwiseAbs().maxCoeff(), 0.05) << r.final_error.transpose();
}

TEST(AirpathMpc, ActuatorLimitsAndRatesHoldInClosedLoop) {
  const LpvTable t = test::synthetic_table();
  AirpathMpcParameters p;
  Eigen::Matrix2d gain;
  gain << 0.8, 0, 0, 0.8;
  // Targets far outside what the actuators can reach: both saturate, rates bind on the way.
  const LoopResult r = closed_loop(t, p, gain, Eigen::Vector2d(0.2, 0.1), {80.0, -30.0}, {-60.0, 40.0});
  EXPECT_EQ(r.failures, 0);
  EXPECT_LT(r.max_limit_violation, 1e-7);
  EXPECT_LT(r.max_rate_violation, 1e-6);
  EXPECT_GT(r.at_limit, 50);  // the run exercises both kinds of limit
  EXPECT_EQ(r.limit_not_flagged, 0);  // the diagnostic says when the targets are out of reach
  EXPECT_TRUE(r.final_at_limit_flag);
  EXPECT_GT(r.at_rate, 2);
}

TEST(AirpathMpc, BothQpsMeetKktIndependently) {
  const LpvTable t = test::synthetic_table();
  AirpathMpc mpc(AirpathMpcParameters{});
  AirpathInput in{1500, 60, 190, 22, 170, 25};
  for (int k = 0; k < 3; ++k) ASSERT_FALSE(mpc.step(t, in).fb_fallback);
  for (const auto* pr : {&mpc.ff_problem(), &mpc.fb_problem()}) {
    const QpSolver& s = pr == &mpc.ff_problem() ? mpc.ff_solver() : mpc.fb_solver();
    const auto k = test::check_kkt(*pr, s.x(), s.y(), s.lambda(), s.mu());
    EXPECT_LT(k.stationarity, 1e-6 * std::max(1.0, pr->f.lpNorm<Eigen::Infinity>()));
    EXPECT_LT(k.primal, 1e-6);
    EXPECT_LT(k.dual_sign, 1e-9);
    EXPECT_LT(k.complementarity, 1e-6);
  }
}

TEST(AirpathMpc, MoreBoostClosesTheVgtInOurConvention) {
  // u_vgt is % open (100 = fully open): raising the p_im target must lower u_vgt.
  const LpvTable t = test::synthetic_table();
  AirpathMpc mpc(AirpathMpcParameters{});
  const auto z = t.airpath_at(1500, 60).z_ss;
  mpc.set_initial_actuators(t.airpath_at(1500, 60).v_ss[0], t.airpath_at(1500, 60).v_ss[1]);
  const AirpathOutput o = mpc.step(t, AirpathInput{1500, 60, z[0] + 20.0, z[1], z[0], z[1]});
  EXPECT_LT(o.u_vgt_pct, t.airpath_at(1500, 60).v_ss[1] - 1.0);
}

TEST(AirpathMpc, BadMeasurementHoldsTheFeedbackAndSaysSo) {
  const LpvTable t = test::synthetic_table();
  AirpathMpc mpc(AirpathMpcParameters{});
  AirpathInput in{1500, 60, 180, 24, 175, 25};
  const AirpathOutput a = mpc.step(t, in);
  in.p_im_kPa = std::nan("");
  const AirpathOutput b = mpc.step(t, in);
  EXPECT_TRUE(b.fb_fallback);
  EXPECT_FALSE(b.ff_fallback);
  EXPECT_NE(std::string(b.message).find("measurement"), std::string::npos);
  EXPECT_TRUE(std::isfinite(b.u_egr_pct) && std::isfinite(b.u_vgt_pct));
  in.N_e_rpm = std::nan("");
  const AirpathOutput c = mpc.step(t, in);
  EXPECT_TRUE(c.ff_fallback && c.fb_fallback);
  EXPECT_EQ(c.u_egr_pct, b.u_egr_pct);  // held
  (void)a;
}

TEST(AirpathMpc, SolverFailureHoldsASafeCommandWithinTheLimits) {
  const LpvTable t = test::synthetic_table();
  AirpathMpcParameters p;
  AirpathMpc good(p);
  p.qp.max_iterations = 1;
  AirpathMpc failing(p);
  const auto v_ss = t.airpath_at(1500, 60).v_ss;
  failing.set_initial_actuators(v_ss[0], v_ss[1]);
  const AirpathOutput o = failing.step(t, AirpathInput{1500, 60, 200, 15, 170, 25});
  EXPECT_TRUE(o.ff_fallback);
  EXPECT_TRUE(o.fb_fallback);
  EXPECT_EQ(o.ff_status, QpStatus::IterationLimit);
  EXPECT_NE(std::string(o.message).find("held"), std::string::npos) << o.message;
  // Held at the initial position, which lies inside the limits.
  EXPECT_NEAR(o.u_egr_pct, v_ss[0], 1e-12);
  EXPECT_NEAR(o.u_vgt_pct, v_ss[1], 1e-12);
  (void)good;
}

TEST(AirpathMpc, SaveRestoreReproducesTheContinuationExactly) {
  const LpvTable t = test::synthetic_table();
  AirpathMpcParameters p;
  AirpathMpc mpc(p);
  test::AirpathPlant plant{&t};
  plant.z << 170, 25;
  auto run = [&](AirpathMpc& c, test::AirpathPlant& pl, int n, std::vector<double>* out) {
    for (int k = 0; k < n; ++k) {
      const AirpathOutput o = c.step(t, AirpathInput{1500, 60, 185, 22, pl.z[0], pl.z[1]});
      pl.step(1500, 60, Eigen::Vector2d(o.u_egr_pct, o.u_vgt_pct));
      if (out) out->push_back(o.u_vgt_pct);
    }
  };
  run(mpc, plant, 10, nullptr);
  std::vector<double> state(mpc.state_size());
  mpc.save_state(state.data());
  test::AirpathPlant plant2 = plant;
  std::vector<double> a, b;
  run(mpc, plant, 10, &a);
  AirpathMpc other(p);
  other.restore_state(state.data());
  run(other, plant2, 10, &b);
  EXPECT_EQ(a, b);
}

}  // namespace
}  // namespace dieselmpc::hierarchicalmpc
