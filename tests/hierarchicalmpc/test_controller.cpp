// The controller object: multi-rate scheduling, baseline mode, the whole hierarchy in closed loop on
// synthetic LPV plants, fallbacks and state save/restore.
#include <gtest/gtest.h>

#include <cmath>
#include <algorithm>
#include <cstdio>
#include <string>
#include <thread>
#include <vector>

#include "dieselmpc/hierarchicalmpc/hierarchical_controller.hpp"
#include "dieselmpc/lpv/lpv_file.hpp"
#include "dieselmpc/hierarchicalmpc/reference/synthetic_lpv.hpp"

namespace dieselmpc::hierarchicalmpc {
namespace {

Targets lookup(double N_e, double w) {
  return Targets{w, reference::synthetic_p_im_kPa(N_e, w), reference::synthetic_chi_egr_pct(N_e, w)};
}

TEST(Controller, EveryCommunicationStepKeepsBothDesignRates) {
  // Steps that divide the sample times, multiples, and neither (0.02, 0.03, 0.16 s: what third-party
  // tools pick): 4.8 s always holds 48 EMPC and 96 airpath samples, each run exactly once.
  const LpvTable t = reference::synthetic_table();
  for (double h : {0.01, 0.02, 0.025, 0.03, 0.05, 0.1, 0.16, 0.6}) {
    HierarchicalController c(t, ControllerParameters{});
    int empc_runs = 0, air_runs = 0, max_air_per_step = 0;
    const int calls = static_cast<int>(std::lround(4.8 / h));
    for (int k = 0; k < calls; ++k) {
      const auto& o = c.step(k * h, h, Measurements{1500, 170, 25, 900, 2.0}, lookup(1500, 60));
      empc_runs += o.diagnostics.empc_samples;
      air_runs += o.diagnostics.airpath_samples;
      max_air_per_step = std::max(max_air_per_step, o.diagnostics.airpath_samples);
      EXPECT_EQ(o.diagnostics.airpath_sampled, o.diagnostics.airpath_samples > 0);
    }
    EXPECT_EQ(empc_runs, 48) << "h = " << h;
    EXPECT_EQ(air_runs, 96) << "h = " << h;
    EXPECT_EQ(max_air_per_step, static_cast<int>(std::ceil(h / 0.05 - 1e-9))) << "h = " << h;
  }
}

TEST(Controller, WithHeldInputsTheCommandsDoNotDependOnTheCommunicationStep) {
  // The samples run at t0 + k·Ts whatever the step: with the inputs constant, every step size gives
  // bit-identical outputs at the communication points the step sizes share (multiples of 0.8 s).
  const LpvTable t = reference::synthetic_table();
  ControllerParameters p;
  p.empc.soot_limit_enabled = true;
  p.empc.soot_max_pct = 1.5;
  std::vector<std::vector<double>> runs;
  for (double h : {0.05, 0.01, 0.02, 0.025, 0.1, 0.16}) {
    HierarchicalController c(t, p);
    c.set_initial_actuators(40, 60);
    std::vector<double> at_shared_points;
    const int calls = static_cast<int>(std::lround(4.0 / h)), per_point = static_cast<int>(std::lround(0.8 / h));
    for (int k = 0; k < calls; ++k) {
      const auto& o = c.step(k * h, h, Measurements{1500, 150, 20, 900, 2.0}, lookup(1500, 70));
      if ((k + 1) % per_point == 0)
        at_shared_points.insert(at_shared_points.end(), {o.commands.u_egr_pct, o.commands.u_vgt_pct,
                                                         o.commands.w_inj_adj_mg, o.commands.p_im_adj_kPa,
                                                         o.commands.chi_egr_adj_pct});
    }
    ASSERT_EQ(at_shared_points.size(), 25u) << "h = " << h;
    runs.push_back(at_shared_points);
  }
  for (std::size_t i = 1; i < runs.size(); ++i) EXPECT_EQ(runs[i], runs[0]) << "run " << i;
  EXPECT_NE(runs[0][0], runs[0][20]);  // the commands moved: the comparison is not between constants
}

TEST(Controller, BaselinePassesTheLookUpTargetsAndTheFuelDemandThrough) {
  const LpvTable t = reference::synthetic_table();
  ControllerParameters p;
  p.empc_enabled = false;
  HierarchicalController c(t, p);
  for (int k = 0; k < 10; ++k) {
    const Targets trg = lookup(1500, 40 + 3 * k);
    const auto& o = c.step(0.05 * k, 0.05, Measurements{1500, 160, 26, 900, 2.0}, trg);
    EXPECT_EQ(o.commands.p_im_adj_kPa, trg.p_im_trg_kPa);
    EXPECT_EQ(o.commands.chi_egr_adj_pct, trg.chi_egr_trg_pct);
    EXPECT_EQ(o.commands.w_inj_adj_mg, trg.w_inj_trg_mg);
    EXPECT_FALSE(o.diagnostics.empc_sampled);
  }
}

TEST(Controller, FuelNeverExceedsTheDemandBetweenEmpcSamples) {
  const LpvTable t = reference::synthetic_table();
  HierarchicalController c(t, ControllerParameters{});
  c.step(0.0, 0.05, Measurements{1500, 170, 25, 900, 2.0}, lookup(1500, 80));
  const auto& o = c.step(0.05, 0.05, Measurements{1500, 170, 25, 900, 2.0}, lookup(1500, 30));  // tip-out mid-sample
  EXPECT_FALSE(o.diagnostics.empc_sampled);
  EXPECT_LE(o.commands.w_inj_adj_mg, 30.0);
  EXPECT_GE(o.commands.w_inj_adj_mg, 27.0 - 1e-12);
}

// Issue 14 item 7: at zero fuel demand (motoring) the fuel command is exactly 0 at every sample, EMPC
// samples included: the QP's solution meets its band [0.9, 1] w_inj_trg only to its tolerance, and a plant
// whose fuel range starts at 0 warned of -1e-12 mg at every step.
TEST(Controller, FuelCommandStaysInTheBandAtZeroDemand) {
  const LpvTable t = reference::synthetic_table();
  HierarchicalController c(t, ControllerParameters{});
  int empc_samples = 0;
  for (int k = 0; k < 40; ++k) {
    const double w = k < 10 ? 60.0 - 6.0 * k : 0.0;  // a tip-out to motoring
    const auto& o = c.step(0.05 * k, 0.05, Measurements{1500, 150, 20, 900, 2.0}, lookup(1500, w));
    empc_samples += o.diagnostics.empc_samples;
    EXPECT_GE(o.commands.w_inj_adj_mg, 0.9 * w) << "step " << k;
    EXPECT_LE(o.commands.w_inj_adj_mg, w) << "step " << k;
    if (w == 0.0) {
      EXPECT_EQ(o.commands.w_inj_adj_mg, 0.0) << "step " << k;
    }
  }
  EXPECT_GE(empc_samples, 20);
}

struct CycleResult {
  double nox_sum = 0, soot_max = 0, soot_excess = 0, track_err = 0;
  double empc_fallbacks = 0, airpath_fallbacks = 0;
};

// The hierarchy on synthetic plants: airpath plant (Ts 0.05) with mismatch, emissions plant (Ts 0.1)
// driven by the actual p_im and chi_egr; tip-in/tip-out and a speed ramp as in the paper's case study.
CycleResult run_cycle(const LpvTable& t, const ControllerParameters& p) {
  HierarchicalController c(t, p);
  Eigen::Matrix2d gain;
  gain << 0.85, 0.05, -0.05, 1.15;
  reference::AirpathPlant air{&t, gain, Eigen::Vector2d(0.2, -0.05)};
  reference::EmissionsPlant emis{&t, 1.1, Eigen::Vector2d(2.0, 0.0)};
  air.z = t.airpath_at(1200, 40).z_ss;
  emis.x = t.emissions_at(1200, 40).x_ss;
  c.set_initial_actuators(t.airpath_at(1200, 40).v_ss[0], t.airpath_at(1200, 40).v_ss[1]);
  CycleResult r;
  const double h = 0.05;
  for (int k = 0; k < 400; ++k) {  // 20 s
    const double time = k * h;
    const double N_e = time < 10 ? 1200 : 1200 + 80 * (time - 10);  // ramp after 10 s
    const double w = time < 2 ? 40 : time < 6 ? 90 : 45;            // tip-in at 2 s, tip-out at 6 s
    const auto& o = c.step(time, h, Measurements{N_e, air.z[0], air.z[1], emis.x[0], emis.x[1]}, lookup(N_e, w));
    r.empc_fallbacks = o.diagnostics.empc_fallback_count;
    r.airpath_fallbacks = o.diagnostics.airpath_fallback_count;
    air.step(N_e, o.commands.w_inj_adj_mg, Eigen::Vector2d(o.commands.u_egr_pct, o.commands.u_vgt_pct));
    if (k % 2 == 1) {
      emis.step(N_e, Eigen::Vector3d(air.z[0], air.z[1], o.commands.w_inj_adj_mg));
      r.nox_sum += emis.x[0];
      r.soot_max = std::max(r.soot_max, emis.x[1]);
      if (p.empc.soot_limit_enabled) r.soot_excess += std::max(0.0, emis.x[1] - p.empc.soot_max_pct);
    }
    if (time > 18.0) r.track_err = std::max(r.track_err, std::abs(air.z[0] - o.commands.p_im_adj_kPa));
  }
  return r;
}

TEST(Controller, HierarchyInClosedLoopReducesNoxAndRespectsTheSootLimit) {
  const LpvTable t = reference::synthetic_table();
  ControllerParameters base;
  base.empc_enabled = false;
  const CycleResult b = run_cycle(t, base);
  ControllerParameters high_nox;  // EMPC-B-like: high NOx penalty, no soot limit
  high_nox.empc.eta = 1e-2;
  const CycleResult e = run_cycle(t, high_nox);
  EXPECT_EQ(e.empc_fallbacks, 0);
  EXPECT_EQ(e.airpath_fallbacks, 0);
  EXPECT_LT(e.nox_sum, 0.97 * b.nox_sum);  // the EMPC lowers cumulative NOx against the baseline
  EXPECT_LT(e.track_err, 1.0);             // and the airpath MPC tracks the adjusted p_im
  ControllerParameters limited = high_nox;  // EMPC-D-like: with a soot limit just under the peak
  limited.empc.soot_limit_enabled = true;
  limited.empc.soot_max_pct = 0.9 * e.soot_max;
  limited.empc.zeta = 100.0;
  const CycleResult d = run_cycle(t, limited);
  EXPECT_EQ(d.empc_fallbacks, 0);
  EXPECT_LT(d.soot_max, e.soot_max);
  std::printf("cumulative NOx: baseline %.0f, high eta %.0f, with soot limit %.0f; peak soot %.2f -> %.2f %%\n",
              b.nox_sum, e.nox_sum, d.nox_sum, e.soot_max, d.soot_max);
}

TEST(Controller, FallbackIsReportedAndCommandsStayFinite) {
  const LpvTable t = reference::synthetic_table();
  HierarchicalController c(t, ControllerParameters{});
  c.step(0.0, 0.05, Measurements{1500, 170, 25, 900, 2.0}, lookup(1500, 60));
  c.step(0.05, 0.05, Measurements{1500, 170, 25, 900, 2.0}, lookup(1500, 60));
  const auto& o = c.step(0.1, 0.05, Measurements{1500, 170, 25, std::nan(""), 2.0}, lookup(1500, 60));
  EXPECT_TRUE(o.diagnostics.empc_fallback);
  EXPECT_EQ(o.diagnostics.empc_status, static_cast<int>(QpStatus::InvalidInput));
  EXPECT_NE(std::string(o.diagnostics.message).find("NOx_ppm"), std::string::npos) << o.diagnostics.message;
  EXPECT_EQ(o.commands.p_im_adj_kPa, lookup(1500, 60).p_im_trg_kPa);
  EXPECT_TRUE(std::isfinite(o.commands.u_egr_pct) && std::isfinite(o.commands.u_vgt_pct));
  EXPECT_EQ(o.diagnostics.empc_fallback_count, 1);
}

TEST(Controller, SaveRestoreContinuesBitIdentically) {
  const LpvTable t = reference::synthetic_table();
  ControllerParameters p;
  p.empc.soot_limit_enabled = true;
  p.empc.soot_max_pct = 3.0;
  HierarchicalController c(t, p);
  auto meas = [](int k) { return Measurements{1500.0 + k, 170.0 + 0.1 * k, 25.0, 900.0 + 5 * k, 2.0 + 0.02 * k}; };
  for (int k = 0; k < 13; ++k) c.step(0.01 * k, 0.01, meas(k), lookup(1500, 60));
  const std::vector<double> s = c.save_state();
  std::vector<double> a, b;
  for (int k = 13; k < 40; ++k) {
    const auto& o = c.step(0.01 * k, 0.01, meas(k), lookup(1500, 60));
    a.insert(a.end(), {o.commands.u_egr_pct, o.commands.u_vgt_pct, o.commands.w_inj_adj_mg, o.commands.p_im_adj_kPa});
  }
  HierarchicalController d(t, p);
  d.restore_state(s);
  for (int k = 13; k < 40; ++k) {
    const auto& o = d.step(0.01 * k, 0.01, meas(k), lookup(1500, 60));
    b.insert(b.end(), {o.commands.u_egr_pct, o.commands.u_vgt_pct, o.commands.w_inj_adj_mg, o.commands.p_im_adj_kPa});
  }
  EXPECT_EQ(a, b);
  // A state of an instance with another horizon is refused with a clear error.
  ControllerParameters q = p;
  q.empc.horizon = 12;
  HierarchicalController e(t, q);
  EXPECT_THROW(e.restore_state(s), ParameterError);
}

TEST(Controller, WarmAndColdStartedQpsGiveTheSameClosedLoop) {
  // Warm starting changes where the IPM begins, not where it ends: the commands agree to the tolerance
  // (10⁻³ %: the FB's curvature along the airpath's weak direction is small, so the IPM's 10⁻⁸ relative
  // optimality leaves ~10⁻⁴ % along it).
  const LpvTable t = reference::synthetic_table();
  ControllerParameters warm, cold;
  warm.empc.soot_limit_enabled = cold.empc.soot_limit_enabled = true;
  warm.empc.soot_max_pct = cold.empc.soot_max_pct = 3.0;
  cold.empc.warm_start = cold.airpath.warm_start = false;
  HierarchicalController a(t, warm), b(t, cold);
  double max_diff = 0;
  for (int k = 0; k < 60; ++k) {
    const Measurements m{1500.0 + 10 * k, 170.0 + 0.2 * k, 25.0 - 0.05 * k, 900.0 + 4 * k, 2.5 + 0.02 * k};
    const Targets trg = lookup(1500.0 + 10 * k, k < 30 ? 50 : 80);
    const Commands ca = a.step(0.05 * k, 0.05, m, trg).commands;
    const Commands cb = b.step(0.05 * k, 0.05, m, trg).commands;
    max_diff = std::max({max_diff, std::abs(ca.u_egr_pct - cb.u_egr_pct), std::abs(ca.u_vgt_pct - cb.u_vgt_pct),
                         std::abs(ca.p_im_adj_kPa - cb.p_im_adj_kPa), std::abs(ca.w_inj_adj_mg - cb.w_inj_adj_mg)});
  }
  EXPECT_LT(max_diff, 1e-3);
}

TEST(Controller, RunsFromATableReadBackFromItsFile) {
  const LpvTable t = reference::synthetic_table();
  const std::string path = ::testing::TempDir() + "hmpc_controller_table.lpv";
  write_lpv_table_file(path, t);
  HierarchicalController from_file(read_lpv_table_file(path), ControllerParameters{});
  HierarchicalController direct(t, ControllerParameters{});
  std::remove(path.c_str());
  for (int k = 0; k < 10; ++k) {
    const Measurements m{1400, 165, 26, 950, 2.2};
    EXPECT_EQ(from_file.step(0.05 * k, 0.05, m, lookup(1400, 55)).commands.u_vgt_pct,
              direct.step(0.05 * k, 0.05, m, lookup(1400, 55)).commands.u_vgt_pct);
  }
}

TEST(Controller, InstancesInParallelThreadsDoNotInteract) {
  // No shared mutable state: two instances stepping concurrently give what each gives alone.
  const LpvTable t = reference::synthetic_table();
  ControllerParameters p;
  p.empc.soot_limit_enabled = true;
  p.empc.soot_max_pct = 3.0;
  auto run = [&](double w, std::vector<double>& out) {
    HierarchicalController c(t, p);
    for (int k = 0; k < 200; ++k) {
      const auto& o = c.step(0.05 * k, 0.05, Measurements{1500.0 + k, 170.0, 25.0, 900.0 + 3 * k, 2.5}, lookup(1500.0 + k, w));
      out.push_back(o.commands.u_vgt_pct);
      out.push_back(o.commands.chi_egr_adj_pct);
    }
  };
  std::vector<double> seq_a, seq_b, par_a, par_b;
  run(50, seq_a);
  run(90, seq_b);
  std::thread ta([&] { run(50, par_a); });
  std::thread tb([&] { run(90, par_b); });
  ta.join();
  tb.join();
  EXPECT_EQ(par_a, seq_a);
  EXPECT_EQ(par_b, seq_b);
  EXPECT_NE(seq_a, seq_b);
}

TEST(Controller, SampleTimesMustMatchTheTable) {
  const LpvTable t = reference::synthetic_table();
  ControllerParameters p;
  p.airpath.sample_time_s = 0.02;
  try {
    HierarchicalController c(t, p);
    FAIL();
  } catch (const ParameterError& e) {
    EXPECT_NE(std::string(e.what()).find("airpath MPC sample_time_s"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace dieselmpc::hierarchicalmpc
