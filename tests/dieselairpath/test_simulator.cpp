#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <algorithm>
#include <limits>
#include <random>

#include "common.hpp"
#include "dieselmpc/dieselairpath/errors.hpp"
#include "dieselmpc/dieselairpath/simulator.hpp"
#include "dieselmpc/dieselairpath/steady_state.hpp"

namespace dieselmpc::airpath {
namespace {

struct StepResponse {
  double W_c_start, W_c_min, t_min, W_c_end, p_em_0, p_em_at_0p1;
};

// n_e = 1500, u_d = 110, u_egr = 80, u_vgt stepped at t = 0 (airpath-mvem.md section 6, dynamic checkpoints).
StepResponse vgt_step(double from, double to, bool actuator_dynamics) {
  SimulatorOptions o;
  o.actuator_dynamics = actuator_dynamics;
  Simulator sim(test::params(), o);
  sim.initialize_at_steady_state(0, Inputs{1500, 110, 80, from});
  StepResponse r{sim.signals().W_c, 1e9, 0, 0, sim.state()[kPem], 0};
  const Inputs u{1500, 110, 80, to};
  for (int k = 1; k <= 600; ++k) {  // 1 ms steps through the dip
    sim.step(k * 1e-3, u);
    const Signals s = sim.signals();
    if (s.W_c < r.W_c_min) {
      r.W_c_min = s.W_c;
      r.t_min = sim.time();
    }
    if (k == 100) r.p_em_at_0p1 = s.p_em_Pa;
  }
  for (int k = 1; k <= 1540; ++k) sim.step(0.6 + k * 1e-2, u);  // settle: 16 s in all (turbo lag ~1-2 s)
  r.W_c_end = sim.signals().W_c;
  return r;
}

TEST(AirpathDynamics, NonMinimumPhaseWcForVgt75To65) {
  const StepResponse r = vgt_step(75, 65, false);
  EXPECT_NEAR(r.W_c_start, 0.2445, 5e-5);
  EXPECT_NEAR(r.W_c_min, 0.2396, 5e-5);
  EXPECT_NEAR(r.t_min, 0.13, 0.01);
  EXPECT_NEAR(r.W_c_end, 0.2486, 5e-5);
  EXPECT_GT(r.W_c_end, r.W_c_start);  // DC gain of W_c / u_vgt < 0
  EXPECT_NEAR(r.p_em_0, 153648, 1);
  EXPECT_NEAR(r.p_em_at_0p1, 156950, 10);
  // Settles to the steady state of the new inputs.
  EXPECT_NEAR(r.W_c_end, solve_steady_state(test::params(), Inputs{1500, 110, 80, 65}).signals.W_c, 1e-6);
}

TEST(AirpathDynamics, SignReversalForVgt30To25) {
  const StepResponse r = vgt_step(30, 25, false);
  EXPECT_NEAR(r.W_c_start, 0.2345, 5e-5);
  EXPECT_NEAR(r.W_c_min, 0.2175, 5e-5);
  EXPECT_NEAR(r.t_min, 0.23, 0.01);
  EXPECT_NEAR(r.W_c_end, 0.2203, 5e-5);
  EXPECT_LT(r.W_c_end, r.W_c_start);  // DC gain > 0: the sign is reversed against 75 -> 65
}

TEST(AirpathDynamics, WithActuatorDynamicsTheExtremaComeLater) {
  const StepResponse a = vgt_step(75, 65, true);
  // The checkpoint's 4-digit rounding (5e-5) plus the integration error at the default tolerances: the
  // minimum is 0.2396481 converged (rtol 1e-11) and 0.2396500 at the default 1e-8 (docs/dieselairpath.md).
  EXPECT_NEAR(a.W_c_min, 0.2396, 5e-5 + 5e-6);
  EXPECT_NEAR(a.t_min, 0.21, 0.01);
  const StepResponse b = vgt_step(30, 25, true);
  EXPECT_NEAR(b.W_c_min, 0.2176, 5e-5);
  EXPECT_NEAR(b.t_min, 0.31, 0.01);
}

// emissions-physics.md section B: tip-in at 1200 rpm, u_egr 30, u_vgt 50, u_d 100 -> 200 at t = 0, airpath
// open loop: lambda_O drops from 2.14 to 1.07 at once (min 1.05 at about 0.3 s) while the turbo spools up.
TEST(AirpathDynamics, TipInLambdaCollapse) {
  Simulator sim(test::params());
  sim.initialize_at_steady_state(0, Inputs{1200, 100, 30, 50});
  EXPECT_NEAR(sim.signals().lambda_O, 2.14, 5e-3);
  double l_min = 1e9, t_min = 0, l_first = 0;
  for (int k = 1; k <= 1000; ++k) {
    sim.step(k * 1e-3, Inputs{1200, 200, 30, 50});
    const double l = sim.signals().lambda_O;
    if (k == 1) l_first = l;
    if (l < l_min) {
      l_min = l;
      t_min = sim.time();
    }
  }
  EXPECT_NEAR(l_first, 1.07, 5e-3);
  EXPECT_NEAR(l_min, 1.05, 1e-2);  // "about": we find 1.0449 at 0.25 s
  EXPECT_NEAR(t_min, 0.3, 0.06);
  EXPECT_GT(sim.signals().lambda_O, 1.15);  // recovering as boost builds
}

// Hand calculation: a step of the command by d at t = 0 reaches the actuators at the transport delay tau_d;
// then u_egr_eff = u0 + d (1 - K e^(-s/tau1) + (K-1) e^(-s/tau2)) and u_vgt_eff = u0 + d (1 - e^(-s/tau_vgt)),
// s = t - tau_d. The simulator solves the actuator lags exactly (to round-off), also when the delayed
// command arrives inside a communication step (30 ms steps: the 40 and 65 ms delays end inside one).
TEST(AirpathDynamics, ActuatorDelaysAndResponsesMatchTheAnalyticSolution) {
  const Parameters& p = test::params();
  for (const double h : {5e-4, 0.03}) {
  Simulator sim(p);
  sim.initialize_at_steady_state(0, Inputs{1200, 100, 20, 60});
  const Inputs u{1200, 100, 50, 40};
  double max_egr = 0;
  const int n = static_cast<int>(0.2 / h + 0.5);
  for (int k = 1; k <= n; ++k) {
    const double t = k * h;
    sim.step(t, u);
    const Signals s = sim.signals();
    const double se = t - p.tau_degr, sv = t - p.tau_dvgt;
    const double egr = se <= 0 ? 20 : 20 + 30 * (1 - p.K_egr * std::exp(-se / p.tau_egr1) + (p.K_egr - 1) * std::exp(-se / p.tau_egr2));
    const double vgt = sv <= 0 ? 60 : 60 - 20 * (1 - std::exp(-sv / p.tau_vgt));
    ASSERT_NEAR(s.u_egr_eff_pct, egr, 1e-9) << "t = " << t << ", steps of " << h << " s";
    ASSERT_NEAR(s.u_vgt_eff_pct, vgt, 1e-9) << "t = " << t << ", steps of " << h << " s";
    max_egr = std::max(max_egr, s.u_egr_eff_pct);
  }
  EXPECT_GT(max_egr, 50.5);  // the EGR actuator overshoots
  }
}

// A drive-cycle-like scenario whose commands change only on the 10 ms grid, run with 10 ms and with 1 ms
// communication steps: the two integrate the same ODE, so they differ only by integration error, which
// shrinks with the tolerances.
struct Discrepancy {
  double rel_p = 0, rel_w = 0, abs_x = 0;
};
Discrepancy step_size_discrepancy(const SimulatorOptions& o) {
  auto command = [](double t) {
    const int k = static_cast<int>(std::floor(t / 0.01 + 1e-9));
    const double tk = 0.01 * k;
    return Inputs{1200 + 300 * std::sin(tk), tk < 1 ? 60.0 : (tk < 2 ? 200.0 : 90.0), tk < 1.5 ? 20.0 : 60.0,
                  tk < 0.5 ? 70.0 : 45.0};
  };
  Simulator coarse(test::params(), o), fine(test::params(), o);
  coarse.initialize_at_steady_state(0, command(0));
  fine.initialize_at_steady_state(0, command(0));
  Discrepancy d;
  for (int k = 0; k < 300; ++k) {
    const double t0 = 0.01 * k;
    coarse.step(t0 + 0.01, command(t0));
    for (int j = 1; j <= 10; ++j) fine.step(t0 + 0.001 * j, command(t0));
    const State& a = coarse.state();
    const State& b = fine.state();
    d.rel_p = std::max({d.rel_p, std::abs(a[kPim] / b[kPim] - 1), std::abs(a[kPem] / b[kPem] - 1)});
    d.rel_w = std::max(d.rel_w, std::abs(a[kOmegaT] / b[kOmegaT] - 1));
    d.abs_x = std::max({d.abs_x, std::abs(a[kXOim] - b[kXOim]), std::abs(a[kXOem] - b[kXOem])});
  }
  return d;
}

TEST(AirpathDynamics, CommunicationStep10msAnd1msAgree) {
  const Discrepancy d = step_size_discrepancy(SimulatorOptions{});
  // Stated tolerance (docs/dieselairpath.md) at the default tolerances (rtol 1e-8, atol 1 Pa on pressures,
  // which dominates): 1e-4 relative on pressures and turbo speed, 5e-5 absolute on O2 mass fractions.
  EXPECT_LT(d.rel_p, 1e-4);
  EXPECT_LT(d.rel_w, 1e-4);
  EXPECT_LT(d.abs_x, 5e-5);
  RecordProperty("max_rel_pressure", std::to_string(d.rel_p));
  RecordProperty("max_rel_omega", std::to_string(d.rel_w));
  RecordProperty("max_abs_XO", std::to_string(d.abs_x));
  // A hundred times tighter tolerances: the difference is integration error and shrinks.
  SimulatorOptions tight;
  tight.rtol = 1e-10;
  for (double& a : tight.atol) a *= 1e-2;
  const Discrepancy t = step_size_discrepancy(tight);
  EXPECT_LT(t.rel_p, 0.1 * d.rel_p);
  EXPECT_LT(t.rel_w, 0.1 * d.rel_w);
  EXPECT_LT(t.abs_x, 0.1 * d.abs_x);
}

std::vector<State> run(Simulator& sim, double t0, int n) {
  std::vector<State> traj;
  for (int k = 1; k <= n; ++k) {
    const double t = t0 + 0.01 * k;
    sim.step(t, Inputs{1400, k % 50 < 25 ? 180.0 : 70.0, 10.0 + (k % 7) * 5, 40.0 + (k % 11) * 3});
    traj.push_back(sim.state());
  }
  return traj;
}

TEST(AirpathDynamics, SaveRestoreReproducesTheTrajectoryBitForBit) {
  Simulator sim(test::params());
  sim.initialize_at_steady_state(0, Inputs{1400, 100, 30, 50});
  run(sim, 0, 50);  // build up a command history with pending delayed commands
  const Snapshot snap = sim.snapshot();
  const std::vector<State> a = run(sim, sim.time(), 100);
  sim.restore(snap);
  const std::vector<State> b = run(sim, sim.time(), 100);
  // Through the flat serialisation, into a fresh instance.
  Simulator other(test::params());
  other.restore(Simulator::deserialize(Simulator::serialize(snap)));
  const std::vector<State> c = run(other, other.time(), 100);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t k = 0; k < a.size(); ++k)
    for (int i = 0; i < kNumStates; ++i) {
      ASSERT_EQ(a[k][i], b[k][i]) << "step " << k << " state " << i;
      ASSERT_EQ(a[k][i], c[k][i]) << "step " << k << " state " << i;
    }
  EXPECT_EQ(Simulator::deserialize(Simulator::serialize(snap)), snap);
}

// The restart policy (issue 16, off by default): across small command changes CVODE keeps its history; a
// jump, a snapshot and a restore restart it. The trajectory agrees with a restart at every step (the behaviour before) within
// the integration tolerance, far inside the 10 ms / 1 ms accuracy bounds above.
TEST(AirpathDynamics, RestartPolicyKeepsHistoryAcrossSmoothCommandChanges) {
  SimulatorOptions keep_history, restart_always;
  keep_history.keep_history = true;
  Simulator keep(test::params(), keep_history), every(test::params(), restart_always);
  const Inputs u0{1400, 100, 30, 50};
  keep.initialize_at_steady_state(0, u0);
  every.initialize_at_steady_state(0, u0);
  auto command = [](int k) {  // 50 ms steps; smooth speed, fuel and actuator moves, one fuel jump at k = 100
    const double fuel = k >= 100 && k < 140 ? 180.0 : 100.0 + 4.0 * std::sin(0.2 * k);
    return Inputs{1400 + 40.0 * std::sin(0.05 * k), fuel, 30.0 + 10.0 * std::sin(0.1 * k), 50.0 + 8.0 * std::cos(0.07 * k)};
  };
  double p_rel = 0, x_abs = 0, w_rel = 0;
  for (int k = 0; k < 200; ++k) {
    keep.step(0.05 * (k + 1), command(k));
    every.step(0.05 * (k + 1), command(k));
    const State& a = keep.state();
    const State& b = every.state();
    p_rel = std::max({p_rel, std::abs(a[kPim] / b[kPim] - 1), std::abs(a[kPem] / b[kPem] - 1)});
    x_abs = std::max({x_abs, std::abs(a[kXOim] - b[kXOim]), std::abs(a[kXOem] - b[kXOem])});
    w_rel = std::max(w_rel, std::abs(a[kOmegaT] / b[kOmegaT] - 1));
  }
  // Restarts: the first step, the jump up (k = 100) and down (k = 140); every other step continued.
  EXPECT_EQ(keep.statistics().reinits, 3);
  EXPECT_EQ(keep.statistics().continued, 197);
  EXPECT_EQ(every.statistics().reinits, 200);
  EXPECT_EQ(every.statistics().continued, 0);
  // Measured: 1.3e-5, 1.3e-6, 9.7e-6 (the 10 ms / 1 ms accuracy bounds above are 1e-4, 5e-5, 1e-4).
  EXPECT_LT(p_rel, 5e-5);
  EXPECT_LT(x_abs, 5e-6);
  EXPECT_LT(w_rel, 5e-5);
  // A snapshot is a restart point (so restore() reproduces the uninterrupted run bit for bit).
  const long before = keep.statistics().reinits;
  (void)keep.snapshot();
  keep.step(10.05, command(200));
  EXPECT_EQ(keep.statistics().reinits, before + 1);
  keep.step(10.10, command(201));
  EXPECT_EQ(keep.statistics().reinits, before + 1);
}

TEST(AirpathDynamics, MalformedSerializedStateIsRejected) {
  Simulator sim(test::params());
  sim.initialize_at_steady_state(0, Inputs{1400, 100, 30, 50});
  std::vector<double> d = Simulator::serialize(sim.snapshot());
  EXPECT_THROW(Simulator::deserialize(std::span<const double>(d.data(), d.size() - 1)), InvalidInputError);
  auto bad = d;
  bad[0] = 1;
  EXPECT_THROW(Simulator::deserialize(bad), InvalidInputError);
  bad = d;
  bad[4] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(Simulator::deserialize(bad), InvalidInputError);
  // A command given at the start time, right after initialisation, shares the start time with the initial one.
  sim.step(0, Inputs{1400, 150, 30, 50});
  const Snapshot s = sim.snapshot();
  ASSERT_EQ(s.history.size(), 2u);
  EXPECT_EQ(Simulator::deserialize(Simulator::serialize(s)), s);
}

TEST(AirpathDynamics, SteadyStateStaysPut) {
  Simulator sim(test::params());
  sim.initialize_at_steady_state(0, Inputs{1000, 80, 0, 60});
  const State x0 = sim.state();
  for (int k = 1; k <= 100; ++k) sim.step(0.05 * k, Inputs{1000, 80, 0, 60});
  for (int i = 0; i < 5; ++i) EXPECT_NEAR(sim.state()[i] / x0[i], 1.0, 1e-7) << "state " << i;
}

// The WHTC speed range: at every speed from 500 to 2000 rpm, fuel steps 1 <-> 250 mg and actuator sweeps
// over their full ranges, then speed ramps across the range at high fuel. No solver failure.
TEST(AirpathDynamics, WholeWhtcRangeRunsWithoutSolverFailure) {
  const Parameters& p = test::params();
  for (double n = 500; n <= 2000; n += 100) {
    Simulator sim(p);
    sim.initialize_at_steady_state(0, Inputs{n, 1, 0, 100});
    double t = 0;
    auto hold = [&](double seconds, auto cmd) {
      const int steps = static_cast<int>(seconds / 0.01 + 0.5);
      for (int k = 0; k < steps; ++k) {
        sim.step(t + 0.01, cmd(k * 0.01));
        t += 0.01;
        for (double v : sim.state()) ASSERT_TRUE(std::isfinite(v)) << n << " rpm, t = " << t;
      }
    };
    ASSERT_NO_THROW(hold(0.6, [&](double) { return Inputs{n, 250, 0, 100}; })) << n << " rpm, tip-in";
    ASSERT_NO_THROW(hold(0.8, [&](double s) { return Inputs{n, 250, 125 * s, 100 - 100 * s}; })) << n << " rpm, sweep";
    ASSERT_NO_THROW(hold(0.5, [&](double) { return Inputs{n, 1, 100, 20}; })) << n << " rpm, tip-out";
    ASSERT_NO_THROW(hold(0.5, [&](double) { return Inputs{n, 250, 100, 20}; })) << n << " rpm, tip-in closed";
    ASSERT_NO_THROW(hold(0.5, [&](double s) { return Inputs{n, s < 0.25 ? 1.0 : 250.0, 0, 60}; })) << n << " rpm";
    const Signals s = sim.signals();
    EXPECT_GT(s.p_im_Pa, 0.5 * p.p_amb);
    EXPECT_LT(s.p_em_Pa, 20 * p.p_amb);
  }
  Simulator sim(p);
  sim.initialize_at_steady_state(0, Inputs{500, 250, 30, 50});
  for (int k = 1; k <= 600; ++k) {
    const double t = 0.01 * k;
    const double n = t < 3 ? 500 + 500 * t : 2000 - 500 * (t - 3);
    ASSERT_NO_THROW(sim.step(t, Inputs{n, 250, 30, 50})) << "speed ramp, t = " << t;
  }
}

// Torture: a new random command over the whole input range at every step, with random step lengths of
// 1-21 ms, actuator dynamics on and off. No solver failure, physical states throughout.
TEST(AirpathDynamics, RandomCommandsAndVariableStepLengths) {
  const Parameters& p = test::params();
  std::mt19937 rng(20261213);
  std::uniform_real_distribution<double> U(0, 1);
  for (bool dyn : {false, true}) {
    SimulatorOptions o;
    o.actuator_dynamics = dyn;
    Simulator sim(p, o);
    sim.initialize_at_steady_state(0, Inputs{1000, 50, 20, 60});
    double t = 0;
    for (int k = 0; k < 1500; ++k) {
      const Inputs u{500 + 1500 * U(rng), 1 + 249 * U(rng), 100 * U(rng), 20 + 80 * U(rng)};
      const double h = 0.001 + 0.02 * U(rng);
      ASSERT_NO_THROW(sim.step(t + h, u)) << "t = " << t << (dyn ? " (actuator dynamics)" : "");
      t += h;
      ASSERT_GT(sim.state()[kPim], 0.5 * p.p_amb);
      ASSERT_LT(sim.state()[kPem], 20 * p.p_amb);
      ASSERT_GT(sim.state()[kOmegaT], 0);
    }
    EXPECT_DOUBLE_EQ(sim.time(), t);
  }
}

TEST(AirpathDynamics, BadInputsAndOrderAreClearErrors) {
  Simulator sim(test::params());
  EXPECT_THROW(sim.step(1, Inputs{}), InvalidInputError);  // before initialize
  sim.initialize_at_steady_state(0, Inputs{1500, 110, 80, 75});
  EXPECT_THROW(sim.step(0.01, Inputs{1500, std::numeric_limits<double>::quiet_NaN(), 80, 75}), InvalidInputError);
  EXPECT_THROW(sim.step(0.01, Inputs{1500, 110, std::numeric_limits<double>::infinity(), 75}), InvalidInputError);
  sim.step(0.02, Inputs{1500, 110, 80, 75});
  EXPECT_THROW(sim.step(0.01, Inputs{1500, 110, 80, 75}), InvalidInputError);
  EXPECT_DOUBLE_EQ(sim.time(), 0.02);
}

TEST(AirpathDynamics, CvodeFailureCarriesFlagNameMessageAndTime) {
  SimulatorOptions o;
  o.max_steps_per_segment = 3;
  Simulator sim(test::params(), o);
  sim.initialize_at_steady_state(0, Inputs{1500, 110, 80, 75});
  const State before = sim.state();
  try {
    sim.step(5, Inputs{1500, 250, 0, 20});
    FAIL() << "no exception";
  } catch (const SolverError& e) {
    EXPECT_EQ(e.flag_name(), "CV_TOO_MUCH_WORK");
    const std::string m = e.what();
    EXPECT_NE(m.find("CV_TOO_MUCH_WORK"), std::string::npos) << m;
    EXPECT_NE(m.find("mxstep"), std::string::npos) << m;  // CVODE's own message
    EXPECT_NE(m.find("t = 0"), std::string::npos) << m;
  }
  EXPECT_EQ(sim.state(), before);  // the last consistent state is kept
  EXPECT_DOUBLE_EQ(sim.time(), 0);
}

TEST(AirpathDynamics, UndefinedStateIsASolverErrorNotACrash) {
  Simulator sim(test::params());
  State x = solve_steady_state(test::params(), Inputs{1500, 110, 80, 75}).x;
  x[kPim] = -1000;  // outside the model's domain
  sim.initialize(0, x, Inputs{1500, 110, 80, 75});
  try {
    sim.step(0.01, Inputs{1500, 110, 80, 75});
    FAIL() << "no exception";
  } catch (const SolverError& e) {
    EXPECT_NE(std::string(e.what()).find("model undefined"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace dieselmpc::airpath

namespace dieselmpc::airpath {
namespace {

// signals() is kept between two calls at the same time and state (the FMU asks twice per step) and follows
// every step(), restore() and initialize(): always the model at the current state and delayed command.
TEST(AirpathDynamics, SignalsFollowStepRestoreAndInitialize) {
  const Parameters& p = test::params();
  Simulator sim(p);
  sim.initialize_at_steady_state(0, Inputs{1500, 110, 80, 75});
  auto fresh = [&] {
    Signals s;
    EXPECT_TRUE(evaluate(p, ModelOptions{}, sim.state(), sim.delayed_command(), nullptr, &s));
    return s;
  };
  auto same = [](const Signals& a, const Signals& b) {
    return a.p_im_Pa == b.p_im_Pa && a.W_c == b.W_c && a.W_egr == b.W_egr && a.M_e_Nm == b.M_e_Nm &&
           a.T_em_K == b.T_em_K && a.u_vgt_eff_pct == b.u_vgt_eff_pct && a.N_e_rpm == b.N_e_rpm;
  };
  EXPECT_TRUE(same(sim.signals(), fresh()));
  const Snapshot start = sim.snapshot();
  const Signals at_start = sim.signals();
  sim.step(0.05, Inputs{1600, 150, 60, 55});
  const Signals after = sim.signals();
  EXPECT_FALSE(same(after, at_start));
  EXPECT_TRUE(same(after, fresh()));
  EXPECT_TRUE(same(sim.signals(), after));  // asked again: the same
  sim.step(0.05, Inputs{1700, 150, 60, 55});  // a new command at the same time (no time passes)
  EXPECT_TRUE(same(sim.signals(), fresh()));
  EXPECT_EQ(sim.signals().N_e_rpm, 1700);
  sim.restore(start);
  EXPECT_TRUE(same(sim.signals(), at_start));
  sim.initialize_at_steady_state(0, Inputs{1000, 50, 20, 60});
  EXPECT_TRUE(same(sim.signals(), fresh()));
  EXPECT_EQ(sim.signals().N_e_rpm, 1000);
}

}  // namespace
}  // namespace dieselmpc::airpath
