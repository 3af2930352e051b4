// The virtual test cell end to end through the master on the built FMUs, on reduced designs: settled
// steady-state points equal the plant's own steady state; seeded determinism; the instruments' delays in
// the data; failures named by point.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <tuple>
#include <vector>

#include "dieselmpc/test_paths.hpp"
#include "dieselmpc/dieselairpath/fuel_maps.hpp"
#include "dieselmpc/dieselairpath/parameters.hpp"
#include "dieselmpc/dieselairpath/steady_state.hpp"
#include "dieselmpc/emissionsphysics/interface_units.hpp"
#include "dieselmpc/emissionsphysics/model.hpp"
#include "dieselmpc/dyno/dataset.hpp"
#include "dieselmpc/dyno/envelope.hpp"
#include "dieselmpc/dyno/procedures.hpp"
#include "dyno_test_support.hpp"

using namespace dieselmpc::dyno;
namespace ap = dieselmpc::airpath;
namespace ep = dieselmpc::emissionsphysics;
using dyno_test::cell;

namespace {
SteadyStateSettings quick() {
  SteadyStateSettings s;
  s.ramp_s = 1;
  s.settle_min_s = 4;
  s.settle_max_s = 60;
  s.stability_window_s = 2;
  s.average_s = 3;
  s.threads = 2;
  return s;
}

std::size_t col(const SensorSettings& s, const std::string& name) {
  for (const auto& c : export_columns(s))
    if (c.name == name) return c.reading;
  throw std::runtime_error("no column " + name);
}

SteadyPoint point(std::size_t index, std::size_t site, double N, double w, double egr, double vgt) {
  SteadyPoint p;
  p.index = index;
  p.site = site;
  p.cmd = {N, w, egr, vgt};
  return p;
}

// Lag (s) at which the sample-to-sample changes of y best match those of x (cross-correlation peak,
// parabolic interpolation between samples).
double xcorr_lag(const std::vector<double>& x, const std::vector<double>& y, double dt, int max_lag) {
  std::vector<double> dx, dy;
  for (std::size_t i = 1; i < x.size(); ++i) {
    dx.push_back(x[i] - x[i - 1]);
    dy.push_back(y[i] - y[i - 1]);
  }
  // Lags -max_lag..max_lag (negative: y leads x, as a time-aligned reading of a lagged instrument may).
  const int n = static_cast<int>(dx.size());
  std::vector<double> r(2 * max_lag + 1, 0.0);
  for (int k = -max_lag; k <= max_lag; ++k)
    for (int i = std::max(0, -k); i < n && i + k < n; ++i) r[k + max_lag] += dx[i] * dy[i + k];
  int best = 0;
  for (int j = 1; j < static_cast<int>(r.size()); ++j)
    if (r[j] > r[best]) best = j;
  double frac = 0;
  if (best > 0 && best + 1 < static_cast<int>(r.size())) {
    const double a = r[best - 1], b = r[best], c = r[best + 1];
    const double den = a - 2 * b + c;
    if (den < 0) frac = 0.5 * (a - c) / den;
  }
  return (best - max_lag + frac) * dt;
}
}  // namespace

TEST(DynoSteadyState, ReducedDesignSettlesAtThePlantsOwnSteadyStateThroughTheFmus) {
  SteadyDesignOptions o;
  o.points = 3;  // baseline, EGR+, EGR- at the first site
  const Envelope env = provisional_envelope();
  const auto pts = steady_state_design(env, o);
  const SensorSettings sensors;
  const auto s = quick();
  const SteadyOutcome out = run_steady_state(cell(), pts, sensors, s, 1);
  ASSERT_TRUE(out.failures.empty()) << out.failures.front().message;
  ASSERT_EQ(out.results.size(), 3u);

  const ap::Parameters P = ap::load_parameters(DMPC_TEST_RESOURCES_DIR "/dieselairpath/engine_parameters.txt");
  const auto maps = ap::FuelSystemMaps::load(DMPC_TEST_RESOURCES_DIR "/dieselairpath/fuel_system_maps.csv", P.rho_fuel);
  for (const auto& r : out.results) {
    SCOPED_TRACE(r.point.label());
    // Settled by the criterion, and not before the minimum hold.
    EXPECT_LE(r.stability, 1.0);
    EXPECT_GE(r.settle_s, s.settle_min_s - 1e-9);
    // The plant's steady state at the commanded point (solved by the library, not by the co-simulation).
    const auto ss = ap::solve_steady_state(P, ap::Inputs{r.point.cmd.N_e_rpm, r.point.cmd.w_inj_mg, r.point.cmd.u_egr_pct,
                                                         r.point.cmd.u_vgt_pct});
    auto near = [&](const char* name, double expect, double rel) {
      const double got = r.clean_mean[col(sensors, name)];
      EXPECT_NEAR(got, expect, rel * std::fabs(expect)) << name;
    };
    near("p_im", ss.signals.p_im_Pa / 1e3, 2e-3);
    near("p_em", ss.signals.p_em_Pa / 1e3, 2e-3);
    near("maf", ss.signals.W_c * 1e3, 2e-3);
    near("M_e", ss.signals.M_e_Nm, 2e-3);
    near("u_egr", r.point.cmd.u_egr_pct, 1e-6);
    near("u_vgt", r.point.cmd.u_vgt_pct, 1e-6);
    // NOx from the emissions library at that steady state (the FMU is not involved).
    const auto f = maps.evaluate(r.point.cmd.N_e_rpm, r.point.cmd.w_inj_mg);
    ep::Inputs in;
    in.p_im_Pa = ss.signals.p_im_Pa;
    in.T_1_K = ss.signals.T_1_K;
    in.x_r = ss.signals.x_r;
    in.X_Oim = ss.signals.X_Oim;
    in.X_Oe = ss.signals.X_Oe;
    in.lambda_O = ss.signals.lambda_O;
    in.W_eo_kg_s = ss.signals.W_eo;
    in.n_e_rpm = ss.signals.N_e_rpm;
    in.u_delta_mg = ss.signals.w_inj_mg;
    in.theta_soi_deg_atdc = -f.soi_main_degBTDC;
    in.p_rail_bar = 10 * f.p_rail_MPa;
    const auto e = ep::evaluate(ep::Parameters{}, in);
    near("NOx", e.NOx_ppm, 3e-3);
    // Measured mean within 4 standard errors of the noise-free mean; sample sd as documented (3 ppm + 1 %).
    const std::size_t k = col(sensors, "NOx");
    const double sigma = 3.0 + 0.01 * r.clean_mean[k];
    const double n = s.average_s * s.sample_hz;
    EXPECT_NEAR(r.mean[k], r.clean_mean[k], 4 * sigma / std::sqrt(n));
    EXPECT_NEAR(r.sd[k], sigma, 0.35 * sigma);
  }
  // The moves did move: more EGR valve -> more EGR, less NOx (the sensitivity the EMPC uses).
  const std::size_t chi = col(sensors, "chi_egr"), nox = col(sensors, "NOx");
  EXPECT_GT(out.results[1].clean_mean[chi], out.results[0].clean_mean[chi] + 0.5);
  EXPECT_LT(out.results[1].clean_mean[nox], out.results[0].clean_mean[nox]);
  EXPECT_LT(out.results[2].clean_mean[chi], out.results[0].clean_mean[chi] - 0.5);
  EXPECT_GT(out.results[2].clean_mean[nox], out.results[0].clean_mean[nox]);
}

TEST(DynoSteadyState, SameSeedSameNumbersWhateverTheThreadCount) {
  const std::vector<SteadyPoint> pts{point(1, 1, 900, 80, 30, 50), point(2, 2, 1600, 150, 20, 60)};
  const SensorSettings sensors;
  auto s = quick();
  s.threads = 1;
  const auto a = run_steady_state(cell(), pts, sensors, s, 42);
  s.threads = 2;
  const auto b = run_steady_state(cell(), pts, sensors, s, 42);
  const auto c = run_steady_state(cell(), pts, sensors, s, 43);
  ASSERT_EQ(a.results.size(), 2u);
  ASSERT_EQ(b.results.size(), 2u);
  ASSERT_EQ(c.results.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(a.results[i].mean, b.results[i].mean);
    EXPECT_EQ(a.results[i].clean_mean, c.results[i].clean_mean) << "the seed only moves the noise";
    EXPECT_NE(a.results[i].mean, c.results[i].mean);
  }
}

TEST(DynoTransient, DeterministicForAFixedSeedAndTenHertz) {
  const Envelope env = provisional_envelope();
  TransientOptions o;
  o.duration_s = 4;
  o.seed = 5;
  const TransientProgram prog(env, o);
  const SensorSettings sensors;
  auto run = [&](std::uint64_t seed) {
    std::vector<TransientSample> v;
    run_transient(cell(), prog, sensors, TransientSettings{}, seed, [&](const TransientSample& x) { v.push_back(x); });
    return v;
  };
  const auto a = run(5), b = run(5), c = run(6);
  ASSERT_EQ(a.size(), 41u);
  ASSERT_EQ(b.size(), 41u);
  bool noise_differs = false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_NEAR(a[i].t_s, 0.1 * static_cast<double>(i), 1e-9);
    EXPECT_EQ(a[i].reading.measured, b[i].reading.measured) << "t = " << a[i].t_s;
    EXPECT_EQ(a[i].raw, c[i].raw);
    noise_differs = noise_differs || a[i].reading.measured != c[i].reading.measured;
  }
  EXPECT_TRUE(noise_differs);
}

TEST(DynoTransient, InstrumentDelaysShowAsCrossCorrelationLags) {
  const Envelope env = provisional_envelope();
  TransientOptions o;
  o.duration_s = 60;
  o.seed = 2;
  // The program the bounds below were set on (before the coupled load steps): the test is about the
  // instruments, and a lag estimated from 60 s depends on which transients the draw holds.
  o.coupled_step_share = 0;
  const TransientProgram prog(env, o);
  SensorSettings sensors;
  sensors.noise = false;
  const std::size_t nc = sensors.channels.size();
  auto lags = [&](const SensorSettings& ss, bool align) {
    std::vector<double> nox_raw, nox, opa_raw, opa, m_raw, m;
    const std::size_t im = col(ss, "M_e");
    TransientSettings ts;
    ts.time_align = align;
    run_transient(cell(), prog, ss, ts, 1, [&](const TransientSample& x) {
      nox_raw.push_back(x.raw[nc]);
      nox.push_back(x.reading.clean[nc]);
      opa_raw.push_back(x.raw[nc + 2]);
      opa.push_back(x.reading.clean[nc + 1]);
      m_raw.push_back(x.raw[im]);
      m.push_back(x.reading.clean[im]);
    });
    return std::vector<double>{xcorr_lag(nox_raw, nox, 0.1, 15), xcorr_lag(opa_raw, opa, 0.1, 15),
                               xcorr_lag(m_raw, m, 0.1, 15)};
  };
  const auto l = lags(sensors, false);
  // NOx: 0.20 s delay + 0.35 s lag; opacimeter: 0.15 s + 0.10 s; torque flange: 0.02 s lag.
  EXPECT_GE(l[0], 0.17);
  EXPECT_LE(l[0], 0.55);
  EXPECT_GE(l[1], 0.12);
  EXPECT_LE(l[1], 0.25);
  EXPECT_LE(l[2], 0.05);
  // Without the NOx sample line's transport delay the lag drops by about that delay.
  SensorSettings no_delay = sensors;
  no_delay.analysers.nox.transport_delay_s = 0;
  const auto l0 = lags(no_delay, false);
  EXPECT_NEAR(l[0] - l0[0], 0.20, 0.06);
  EXPECT_NEAR(l0[1], l[1], 1e-12);
  // Time alignment (the default) moves each analyser's readings earlier by its mean delay rounded down to the
  // sample: NOx 0.20 + 0.35 = 0.55 -> 0.5 s, opacimeter 0.15 + 0.10 = 0.25 -> 0.2 s; the torque stays.
  const auto shifts = alignment_shifts(sensors, 10);
  EXPECT_EQ(shifts[nc], 5u);
  EXPECT_EQ(shifts[nc + 1], 2u);
  EXPECT_EQ(shifts[col(sensors, "M_e")], 0u);
  const auto la = lags(sensors, true);
  EXPECT_NEAR(l[0] - la[0], 0.5, 0.05);
  EXPECT_NEAR(l[1] - la[1], 0.2, 0.05);
  EXPECT_NEAR(la[2], l[2], 1e-12);
  EXPECT_LE(std::fabs(la[0]), 0.15) << "aligned NOx follows the engine within a sample or so";
  EXPECT_LE(std::fabs(la[1]), 0.1);
}

TEST(DynoFailures, AFailingPointIsNamedAndTheOthersAreKept) {
  dyno_test::Scratch tmp;
  CellConfig cfg = cell().config();
  cfg.params = {"plant.fuel_map_file=" + dyno_test::broken_fuel_map(tmp.path(), 1000).string()};
  const TestCell broken(cfg);
  // Site 1 (1400 rpm) fine; site 2 at 800 rpm fails at its first point, and at the next one started fresh;
  // site 3 fine.
  const std::vector<SteadyPoint> pts{point(1, 1, 1400, 100, 30, 50), point(2, 2, 800, 80, 30, 50),
                                     point(3, 2, 800, 80, 45, 50), point(4, 3, 1600, 120, 20, 60)};
  const auto out = run_steady_state(broken, pts, SensorSettings{}, quick(), 1);
  ASSERT_EQ(out.results.size(), 2u);
  EXPECT_EQ(out.results[0].point.index, 1u);
  EXPECT_EQ(out.results[1].point.index, 4u);
  ASSERT_EQ(out.failures.size(), 2u);
  EXPECT_EQ(out.failures[0].point.index, 2u);
  const std::string& m = out.failures[0].message;
  EXPECT_NE(m.find("point 2 (site 2"), std::string::npos) << m;
  EXPECT_NE(m.find("N_e 800 rpm"), std::string::npos) << m;
  EXPECT_NE(m.find("soi"), std::string::npos) << m;  // the cause, from the FMU's log
  EXPECT_NE(out.failures[1].message.find("point 3 "), std::string::npos) << out.failures[1].message;
}

TEST(DynoFailures, APointThatDoesNotSettleFailsNamingTheChannel) {
  auto s = quick();
  s.settle_min_s = 0;
  s.settle_max_s = 0.5;  // shorter than the stability window: never judged stable
  const std::vector<SteadyPoint> pts{point(1, 1, 1200, 100, 30, 50)};
  const auto out = run_steady_state(cell(), pts, SensorSettings{}, s, 1);
  ASSERT_EQ(out.failures.size(), 1u);
  EXPECT_TRUE(out.results.empty());
  EXPECT_NE(out.failures[0].message.find("point 1 (site 1"), std::string::npos);
  EXPECT_NE(out.failures[0].message.find("not stable after 0.5 s"), std::string::npos) << out.failures[0].message;
}

TEST(DynoTransient, FailureNamesTimeAndEvent) {
  dyno_test::Scratch tmp;
  CellConfig cfg = cell().config();
  cfg.params = {"plant.fuel_map_file=" + dyno_test::broken_fuel_map(tmp.path(), 1000).string()};
  const TestCell broken(cfg);
  Envelope env = provisional_envelope();
  TransientOptions o;
  o.duration_s = 600;
  o.seed = 4;
  const TransientProgram prog(env, o);
  std::size_t rows = 0;
  try {
    run_transient(broken, prog, SensorSettings{}, TransientSettings{}, 1, [&](const TransientSample&) { ++rows; });
    FAIL() << "the program never went below 1000 rpm";
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("transient: failed at t = "), std::string::npos) << m;
    EXPECT_NE(m.find("during '"), std::string::npos) << m;
  }
  (void)rows;
}

// The closed-loop segments: one per shipped tuning, in name order, one sample period after each other; the
// controller's tuning is what the segment sets (two tunings on the same drive program give different actuator
// trajectories, the same tuning the same numbers), and the open-loop cell's commands are not used.
TEST(DynoTransient, ClosedLoopSegmentsRunEachTuningWithTheControllerInTheLoop) {
  const auto segs = closed_loop_segments(DMPC_TEST_RESOURCES_DIR "/hierarchicalmpc", 1, 20, 4);
  ASSERT_EQ(segs.size(), 5u);
  const char* names[] = {"baseline", "empc_a", "empc_b", "empc_c", "empc_d"};
  for (std::size_t k = 0; k < segs.size(); ++k) {
    EXPECT_EQ(segs[k].tuning, names[k]);
    EXPECT_NEAR(segs[k].start_s, 20.1 + 4.1 * static_cast<double>(k), 1e-9);
    EXPECT_FALSE(segs[k].options.actuator_moves);
    if (k > 0) {
      EXPECT_NE(segs[k].options.seed, segs[0].options.seed);
      EXPECT_NE(segs[k].noise_seed, segs[0].noise_seed);
    }
  }
  bool names_empc_enabled = false;
  for (const auto& [name, value] : segs[2].parameters) names_empc_enabled = names_empc_enabled || name == "mpc.empc_enabled";
  EXPECT_TRUE(names_empc_enabled);
  EXPECT_FALSE(dyno_test::closed_loop_cell().actuator_commands());
  EXPECT_TRUE(cell().actuator_commands());

  const SensorSettings sensors;
  std::size_t egr = 0, fuel = 0;
  for (std::size_t i = 0; i < sensors.channels.size(); ++i) {
    if (sensors.channels[i].source == "plant.u_egr_eff") egr = i;
    if (sensors.channels[i].source == "plant.w_inj_used") fuel = i;
  }
  ASSERT_NE(egr, fuel);
  const TransientProgram drive(provisional_envelope(), segs[0].options);
  auto run = [&](const ClosedLoopSegment& sg) {
    TransientSettings ts;
    ts.time_offset_s = sg.start_s;
    ts.parameters = sg.parameters;
    std::vector<TransientSample> v;
    run_transient(dyno_test::closed_loop_cell(), drive, sensors, ts, sg.noise_seed, [&](const TransientSample& x) { v.push_back(x); });
    return v;
  };
  const auto base = run(segs[0]), again = run(segs[0]), empc_b = run(segs[2]);
  ASSERT_EQ(base.size(), 41u);
  ASSERT_EQ(empc_b.size(), 41u);
  EXPECT_NEAR(base.front().t_s, 20.1, 1e-9);
  EXPECT_NEAR(base.back().t_s, 24.1, 1e-9);
  double d_egr = 0, d_fuel = 0;
  for (std::size_t i = 0; i < base.size(); ++i) {
    EXPECT_EQ(base[i].reading.measured, again[i].reading.measured) << "t = " << base[i].t_s;
    d_egr = std::max(d_egr, std::fabs(base[i].raw[egr] - empc_b[i].raw[egr]));
    d_fuel = std::max(d_fuel, std::fabs(base[i].raw[fuel] - empc_b[i].raw[fuel]));
  }
  EXPECT_GT(d_egr + d_fuel, 1.0) << "EMPC-B's tuning moves the actuators or the fuel differently from the baseline's";

  EXPECT_THROW(closed_loop_segments(DMPC_TEST_RESOURCES_DIR "/dyno", 1, 20, 4), std::runtime_error);
}

// The closed-loop cell with the network in the controller's loop (test_cell_closed_loop_nn.ssd, `dyno
// --closed-loop-system`): the cell records the same sources (its own emissions unit, not the network). Of the
// shipped tunings only the soot-limited ones (EMPC-C, D) act differently on the network's emissions (measured on
// the session-11 data), so EMPC-B's segment gives the same numbers in both cells and EMPC-C's drives the engine
// differently once the network's soot, not the engine's, meets the limit (seed 1's EMPC-C program on the calibrated
// envelope: a tip-in 5.7 s in, as in those data).
TEST(DynoTransient, ClosedLoopWithTheNetworkInTheLoopRecordsTheCellsEmissions) {
  const auto segs = closed_loop_segments(DMPC_TEST_RESOURCES_DIR "/hierarchicalmpc", 1, 20, 10);
  ASSERT_EQ(segs.size(), 5u);
  ASSERT_EQ(segs[2].tuning, "empc_b");
  ASSERT_EQ(segs[3].tuning, "empc_c");
  const TestCell& nn = dyno_test::closed_loop_nn_cell();
  EXPECT_FALSE(nn.actuator_commands());
  EXPECT_NE(nn.describe().find("nn=EmissionsNN.fmu"), std::string::npos) << nn.describe();
  const SensorSettings sensors;
  EXPECT_EQ(sensors.emissions.nox.rfind("cell.", 0), 0u) << sensors.emissions.nox;
  EXPECT_EQ(sensors.emissions.soot_mg_m3.rfind("cell.", 0), 0u) << sensors.emissions.soot_mg_m3;
  std::size_t egr = 0, fuel = 0;
  for (std::size_t i = 0; i < sensors.channels.size(); ++i) {
    if (sensors.channels[i].source == "plant.u_egr_eff") egr = i;
    if (sensors.channels[i].source == "plant.w_inj_used") fuel = i;
  }
  ASSERT_NE(egr, fuel);
  const Envelope env = calibration_envelope(DMPC_TEST_RESOURCES_DIR "/calibration");
  auto run = [&](const TestCell& cell, const ClosedLoopSegment& sg) {
    const TransientProgram drive(env, sg.options);
    TransientSettings ts;
    ts.time_offset_s = sg.start_s;
    ts.parameters = sg.parameters;
    std::vector<TransientSample> v;
    run_transient(cell, drive, sensors, ts, sg.noise_seed, [&](const TransientSample& x) { v.push_back(x); });
    return v;
  };
  const auto b_physics = run(dyno_test::closed_loop_cell(), segs[2]), b_nn = run(nn, segs[2]);
  const auto c_physics = run(dyno_test::closed_loop_cell(), segs[3]), c_nn = run(nn, segs[3]);
  ASSERT_EQ(b_nn.size(), 101u);
  ASSERT_EQ(b_nn.size(), b_physics.size());
  ASSERT_EQ(c_nn.size(), c_physics.size());
  for (std::size_t i = 0; i < b_nn.size(); ++i)
    EXPECT_EQ(b_nn[i].reading.measured, b_physics[i].reading.measured) << "t = " << b_nn[i].t_s;
  double d = 0;
  for (std::size_t i = 0; i < c_nn.size(); ++i)
    d = std::max({d, std::fabs(c_nn[i].raw[egr] - c_physics[i].raw[egr]), std::fabs(c_nn[i].raw[fuel] - c_physics[i].raw[fuel])});
  EXPECT_GT(d, 1e-3) << "EMPC-C's soot limit acting on the network's soot moves the actuators or the fuel as on the engine's";
}

// The alignment's shifts are the ones a static model needs: the noise-free NOx and opacity readings, moved
// earlier by the chosen shift, misfit the engine's signal (before the instruments) less than one sample either
// side (MAE over a 300 s program; the t50 rule's 0.4 s for the CLD was one sample short).
TEST(DynoTransient, AlignmentShiftsMinimiseTheMisfitToTheEngineSignal) {
  const Envelope env = provisional_envelope();
  TransientOptions o;
  o.duration_s = 300;
  o.seed = 7;
  const TransientProgram prog(env, o);
  SensorSettings sensors;
  sensors.noise = false;
  const std::size_t nc = sensors.channels.size();
  std::vector<double> nox_raw, nox, opa_raw, opa;
  TransientSettings ts;
  ts.time_align = false;
  run_transient(cell(), prog, sensors, ts, 1, [&](const TransientSample& x) {
    nox_raw.push_back(x.raw[nc]);
    nox.push_back(x.reading.clean[nc]);
    opa_raw.push_back(x.raw[nc + 2]);
    opa.push_back(x.reading.clean[nc + 1]);
  });
  auto mae = [](const std::vector<double>& engine, const std::vector<double>& reading, std::size_t k) {
    double s = 0;
    std::size_t n = 0;
    for (std::size_t i = 0; i + 10 < engine.size(); ++i, ++n) s += std::fabs(engine[i] - reading[i + k]);
    return s / static_cast<double>(n);
  };
  const auto shifts = alignment_shifts(sensors, 10);
  for (const auto& [engine, reading, k, what] :
       {std::tuple{&nox_raw, &nox, shifts[nc], "NOx"}, std::tuple{&opa_raw, &opa, shifts[nc + 1], "opacity"}}) {
    const double at = mae(*engine, *reading, k);
    EXPECT_LT(at, mae(*engine, *reading, k - 1)) << what;
    EXPECT_LT(at, mae(*engine, *reading, k + 1)) << what;
  }
}
