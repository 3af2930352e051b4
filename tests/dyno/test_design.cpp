// The two test programs, without running the cell: the steady-state design moves both actuators around
// the baseline at sites from motoring and idle to full load; the transient program stays inside the
// envelope, spreads its time over the load range, holds every kind of event and is a function of its seed.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>
#include <stdexcept>

#include "dieselmpc/dyno/design.hpp"
#include "dieselmpc/dyno/envelope.hpp"

using namespace dieselmpc::dyno;

namespace {
// A transient command inside the envelope: speed range, fuel between overrun and full load, both actuators in
// their travel. The first bound it breaks, with the command, otherwise success.
::testing::AssertionResult inside_envelope(const Envelope& env, const Command& c) {
  const bool ok = c.N_e_rpm >= env.N_e_min_rpm - 1e-9 && c.N_e_rpm <= env.N_e_max_rpm + 1e-9 &&
                  c.w_inj_mg <= env.fuel_max_mg(c.N_e_rpm) + 1e-9 && c.w_inj_mg >= env.w_inj_overrun_mg - 1e-9 &&
                  c.u_egr_pct >= env.u_egr_min_pct && c.u_egr_pct <= env.u_egr_max_pct &&
                  c.u_vgt_pct >= env.u_vgt_min_pct && c.u_vgt_pct <= env.u_vgt_max_pct;
  if (ok) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "outside the envelope: N_e " << c.N_e_rpm << " rpm, w_inj " << c.w_inj_mg
                                       << " mg (full load " << env.fuel_max_mg(c.N_e_rpm) << "), u_egr " << c.u_egr_pct
                                       << " %, u_vgt " << c.u_vgt_pct << " %";
}
}  // namespace

TEST(DynoDesign, PaperCountIs34SitesOfNineDistinctActuatorSettingsAroundTheBaseline) {
  const Envelope env = provisional_envelope();
  const auto pts = steady_state_design(env, SteadyDesignOptions{});
  ASSERT_EQ(pts.size(), 306u);
  EXPECT_EQ(pts.back().site, 34u);
  for (std::size_t i = 0; i < pts.size(); ++i) EXPECT_EQ(pts[i].index, i + 1);
  double n_lo = 1e9, n_hi = 0;
  for (std::size_t s = 1; s <= 34; ++s) {
    std::vector<SteadyPoint> site;
    for (const auto& p : pts)
      if (p.site == s) site.push_back(p);
    ASSERT_EQ(site.size(), 9u) << "site " << s;
    std::set<std::pair<double, double>> settings;
    std::set<double> egr, vgt;
    for (const auto& p : site) {
      EXPECT_EQ(p.cmd.N_e_rpm, site[0].cmd.N_e_rpm);
      EXPECT_EQ(p.cmd.w_inj_mg, site[0].cmd.w_inj_mg);
      EXPECT_LE(p.cmd.w_inj_mg, env.fuel_max_mg(p.cmd.N_e_rpm) + 1e-9) << p.label();
      EXPECT_GE(p.cmd.w_inj_mg, env.w_inj_overrun_mg - 1e-9);
      EXPECT_DOUBLE_EQ(p.cmd.w_inj_mg, env.fuel_at(p.cmd.N_e_rpm, p.load_fraction));
      EXPECT_GE(p.cmd.u_egr_pct, env.u_egr_min_pct);
      EXPECT_LE(p.cmd.u_egr_pct, env.u_egr_max_pct);
      EXPECT_GE(p.cmd.u_vgt_pct, env.u_vgt_min_pct);
      EXPECT_LE(p.cmd.u_vgt_pct, env.u_vgt_max_pct);
      settings.insert({p.cmd.u_egr_pct, p.cmd.u_vgt_pct});
      egr.insert(p.cmd.u_egr_pct);
      vgt.insert(p.cmd.u_vgt_pct);
    }
    EXPECT_EQ(settings.size(), 9u) << "site " << s << ": the 3 x 3 moves must be distinct";
    EXPECT_EQ(egr.size(), 3u);
    EXPECT_EQ(vgt.size(), 3u);
    // The baseline point is the envelope's baseline at the site.
    const auto& b = site[0];
    EXPECT_EQ(b.move, 0u);
    EXPECT_DOUBLE_EQ(b.cmd.u_egr_pct, env.clamp_egr(env.u_egr_base_pct(b.cmd.N_e_rpm, b.cmd.w_inj_mg)));
    EXPECT_DOUBLE_EQ(b.cmd.u_vgt_pct, env.clamp_vgt(env.u_vgt_base_pct(b.cmd.N_e_rpm, b.cmd.w_inj_mg)));
    // Every move is one step (or two, reflected at a travel end) from the baseline: EGR 30, VGT 25 points.
    const SteadyDesignOptions d;
    ASSERT_EQ(d.egr_step_pct, 30);
    ASSERT_EQ(d.vgt_step_pct, 25);
    for (const auto& p : site) {
      const double de = std::fabs(p.cmd.u_egr_pct - b.cmd.u_egr_pct), dv = std::fabs(p.cmd.u_vgt_pct - b.cmd.u_vgt_pct);
      EXPECT_TRUE(de == 0 || std::fabs(de - 30) < 1e-9 || std::fabs(de - 60) < 1e-9) << p.label();
      EXPECT_TRUE(dv == 0 || std::fabs(dv - 25) < 1e-9 || std::fabs(dv - 50) < 1e-9) << p.label();
    }
    n_lo = std::min(n_lo, b.cmd.N_e_rpm);
    n_hi = std::max(n_hi, b.cmd.N_e_rpm);
    if (s > 1) {
      const auto& prev = *std::find_if(pts.begin(), pts.end(), [&](const SteadyPoint& p) { return p.site == s - 1; });
      EXPECT_LE(prev.cmd.N_e_rpm, b.cmd.N_e_rpm) << "sites run in speed order";
    }
  }
  // Spread over the speed range and the load range (Halton: no two sites close in both).
  EXPECT_LT(n_lo, 700);
  EXPECT_GT(n_hi, 1900);
  // The regions the test cycles visit: the low-speed edge (sites 1-3 at the lowest speed: motoring, idle at
  // zero torque, full load; the provisional envelope's warm idle is its lowest speed, so no second idle site),
  // motoring (the plant's minimum fuel), very low load (between motoring and 5 % torque), up to full load.
  ASSERT_EQ(env.N_e_idle_rpm, env.N_e_min_rpm);
  const double low_site_loads[3] = {-1.0, env.idle_load_fraction(env.N_e_min_rpm), 1.0};
  for (std::size_t s = 0; s < 3; ++s) {
    const SteadyPoint& b = pts[9 * s];
    EXPECT_EQ(b.site, s + 1);
    EXPECT_DOUBLE_EQ(b.cmd.N_e_rpm, env.N_e_min_rpm);
    EXPECT_EQ(b.load_fraction, low_site_loads[s]) << b.label();
  }
  EXPECT_NEAR(pts[9].cmd.w_inj_mg, env.fuel_idle_mg(env.N_e_min_rpm), 1e-9);
  EXPECT_GT(pts[27].cmd.N_e_rpm, env.N_e_min_rpm) << "then the Halton sites";
  std::size_t motoring = 0, low = 0, fuelled = 0, full = 0;
  for (const auto& p : pts) {
    if (p.move != 0) continue;
    motoring += p.cmd.w_inj_mg == env.w_inj_overrun_mg;
    low += p.load_fraction > -1 && p.load_fraction < 0;
    fuelled += p.load_fraction >= 0;
    full += p.load_fraction == 1.0;
  }
  EXPECT_EQ(motoring, 3u) << "the low-speed site and two Halton sites";
  EXPECT_EQ(low, 5u) << "idle and four very-low-load sites";
  EXPECT_EQ(fuelled, 26u);
  EXPECT_EQ(full, 3u) << "the low-speed site and two Halton sites";
}

TEST(DynoDesign, RemainderSiteAndBadOptions) {
  SteadyDesignOptions o;
  o.points = 12;
  const auto pts = steady_state_design(provisional_envelope(), o);
  ASSERT_EQ(pts.size(), 12u);
  EXPECT_EQ(pts.back().site, 2u);
  std::size_t second = 0;
  for (const auto& p : pts) second += p.site == 2;
  EXPECT_EQ(second, 3u);
  o.points = 0;
  EXPECT_THROW(steady_state_design(provisional_envelope(), o), std::invalid_argument);
  o.points = 5;
  o.motoring_share = 0.5;
  o.low_load_share = 0.3;
  o.full_load_share = 0.2;  // nothing left for the fuelled range
  EXPECT_THROW(steady_state_design(provisional_envelope(), o), std::invalid_argument);
  o.full_load_share = -0.1;
  EXPECT_THROW(steady_state_design(provisional_envelope(), o), std::invalid_argument);
}

TEST(DynoDesign, TransientProgramStaysInTheEnvelopeAndHoldsEveryKindOfEvent) {
  const Envelope env = provisional_envelope();
  TransientOptions o;
  o.seed = 3;
  const TransientProgram prog(env, o);
  int tipin = 0, tipout = 0, ramp = 0, act = 0, overrun = 0, idle = 0, end_stop = 0;
  for (const auto& e : prog.events()) {
    idle += e.what.rfind("to idle", 0) == 0;
    end_stop += e.what.find("(end stop, step)") != std::string::npos;
    tipin += e.what.rfind("tip-in", 0) == 0;
    tipout += e.what.rfind("tip-out", 0) == 0;
    overrun += e.what.find("overrun") != std::string::npos;
    ramp += e.what.rfind("speed ramp", 0) == 0;
    act += e.what.rfind("actuator", 0) == 0;
  }
  EXPECT_GT(tipin, 10);
  EXPECT_GT(tipout, 10);
  EXPECT_GT(overrun, 2);
  EXPECT_GT(ramp, 10);
  EXPECT_GT(act, 10);
  EXPECT_GT(idle, 5);
  EXPECT_GT(end_stop, 5);
  double w_max_rate = 0, n_max_rate = 0, n_lo = 1e9, n_hi = 0;
  double t_full_s = 0, t_overrun_s = 0, max_egr_offset = 0, max_vgt_offset = 0;
  double egr_lo = 1e9, egr_hi = -1e9, vgt_lo = 1e9, vgt_hi = -1e9;
  double t_egr_stop_s[2] = {0, 0}, t_vgt_stop_s[2] = {0, 0};  // time at the end stops (closed, open)
  Command prev = prog.command(0);
  for (double t = 0.01; t <= 1200; t += 0.01) {
    const Command c = prog.command(t);
    EXPECT_TRUE(inside_envelope(env, c)) << "t = " << t << " s";
    n_max_rate = std::max(n_max_rate, std::fabs(c.N_e_rpm - prev.N_e_rpm) / 0.01);
    w_max_rate = std::max(w_max_rate, std::fabs(c.w_inj_mg - prev.w_inj_mg) / 0.01);
    n_lo = std::min(n_lo, c.N_e_rpm);
    n_hi = std::max(n_hi, c.N_e_rpm);
    t_full_s += c.w_inj_mg >= env.fuel_max_mg(c.N_e_rpm) - 1e-9 ? 0.01 : 0;
    t_overrun_s += c.w_inj_mg < env.fuel_min_mg(c.N_e_rpm) ? 0.01 : 0;
    // Offsets where the baseline is not clamped at a travel end (clamping only shortens them).
    const double eb = env.u_egr_base_pct(c.N_e_rpm, c.w_inj_mg), vb = env.u_vgt_base_pct(c.N_e_rpm, c.w_inj_mg);
    if (c.u_egr_pct > env.u_egr_min_pct && c.u_egr_pct < env.u_egr_max_pct) max_egr_offset = std::max(max_egr_offset, std::fabs(c.u_egr_pct - eb));
    if (c.u_vgt_pct > env.u_vgt_min_pct && c.u_vgt_pct < env.u_vgt_max_pct) max_vgt_offset = std::max(max_vgt_offset, std::fabs(c.u_vgt_pct - vb));
    egr_lo = std::min(egr_lo, c.u_egr_pct), egr_hi = std::max(egr_hi, c.u_egr_pct);
    t_egr_stop_s[0] += c.u_egr_pct == env.u_egr_min_pct ? 0.01 : 0;
    t_egr_stop_s[1] += c.u_egr_pct == env.u_egr_max_pct ? 0.01 : 0;
    t_vgt_stop_s[0] += c.u_vgt_pct == env.u_vgt_min_pct ? 0.01 : 0;
    t_vgt_stop_s[1] += c.u_vgt_pct == env.u_vgt_max_pct ? 0.01 : 0;
    vgt_lo = std::min(vgt_lo, c.u_vgt_pct), vgt_hi = std::max(vgt_hi, c.u_vgt_pct);
    prev = c;
    if (HasFailure()) break;
  }
  EXPECT_LE(n_max_rate, 300 * 1.01) << "dyno ramps are at most 300 rpm/s";
  // The time spreads over the load range (no pile-up at full load), and the actuator moves span the whole
  // travel the controllers use (issue 12: the wide moves go far beyond the near ones of +-15 / +-12 points).
  EXPECT_LT(t_full_s, 0.3 * 1200) << "time at full load";
  EXPECT_GT(t_full_s, 0.02 * 1200);
  EXPECT_GT(t_overrun_s, 0.02 * 1200);
  EXPECT_GT(max_egr_offset, 2 * o.egr_offset_max_pct);
  EXPECT_GT(max_vgt_offset, 2 * o.vgt_offset_max_pct);
  EXPECT_LT(egr_lo, env.u_egr_min_pct + 5);
  EXPECT_GT(egr_hi, env.u_egr_max_pct - 5);
  EXPECT_EQ(env.u_egr_max_pct, 100);
  EXPECT_LT(vgt_lo, env.u_vgt_min_pct + 5);
  EXPECT_GT(vgt_hi, env.u_vgt_max_pct - 5);
  // The end stops are held (stepped there; the EGR actuator's overshoot past them is the plant's, docs/dyno.md).
  for (int k = 0; k < 2; ++k) {
    EXPECT_GT(t_egr_stop_s[k], 0.02 * 1200) << "EGR end stop " << k;
    EXPECT_GT(t_vgt_stop_s[k], 0.02 * 1200) << "VGT end stop " << k;
  }
  EXPECT_GT(w_max_rate, 100) << "tip-ins are fast (fuel rising by more than 100 mg/s somewhere)";
  EXPECT_LT(n_lo, env.N_e_min_rpm + 200);
  EXPECT_GT(n_hi, env.N_e_max_rpm - 200);
}

TEST(DynoDesign, TransientProgramIsAFunctionOfTheSeed) {
  const Envelope env = provisional_envelope();
  TransientOptions a, b;
  a.seed = b.seed = 11;
  const TransientProgram p1(env, a), p2(env, b);
  b.seed = 12;
  const TransientProgram p3(env, b);
  double diff12 = 0, diff13 = 0;
  for (double t = 0; t <= 1200; t += 0.37) {
    diff12 = std::max(diff12, std::fabs(p1.command(t).w_inj_mg - p2.command(t).w_inj_mg));
    diff13 = std::max(diff13, std::fabs(p1.command(t).w_inj_mg - p3.command(t).w_inj_mg));
  }
  EXPECT_EQ(diff12, 0.0);
  EXPECT_GT(diff13, 20.0);
}

// The FTP runs at the envelope's top speed (2000 rpm) for 6 % of its time; uniform speed targets left the data
// below 1942 rpm. A quarter of the speed ramps go to the top speed: a property of the generator, so over several
// seeds (one seed's draw is a handful of visits: seed 3 held it for 1.2 % of 2400 s, seed 5 for 22 %). The event
// mix starts a visit with 16 % (speed ramp) x 25 % (top_speed_share) = 4 % of the events and ends it with the next
// speed ramp or idle event (26 %), so the chain holds the top speed for about 0.04 / (0.04 + 0.26) = 13 % of its
// events. The mean over seeds 1-8 must reach at least the FTP's 6 %, the generator's aim (measured: 11.0 %);
// without top-speed targets it stays below 1 % (the former program: the top speed only by chance).
TEST(DynoDesign, TransientProgramHoldsTheTopSpeed) {
  const Envelope env = provisional_envelope();
  auto share_at_top = [&](const TransientOptions& opt) {
    const TransientProgram prog(env, opt);
    double t_top_s = 0;
    for (double t = 0; t <= opt.duration_s; t += 0.01) t_top_s += prog.command(t).N_e_rpm >= env.N_e_max_rpm - 1e-9 ? 0.01 : 0;
    return t_top_s / opt.duration_s;
  };
  constexpr int kSeeds = 8;
  double mean_with = 0, mean_without = 0;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    TransientOptions o;
    o.seed = seed;
    o.duration_s = 2400;
    mean_with += share_at_top(o) / kSeeds;
    o.top_speed_share = 0;
    mean_without += share_at_top(o) / kSeeds;
  }
  EXPECT_GT(mean_with, 0.06) << "mean share of the time at the top speed over seeds 1-" << kSeeds;
  EXPECT_LT(mean_without, 0.01);
}

// The closed-loop segments' drive program: the dyno sets speed and fuel demand only (the controller moves the
// actuators), with every other kind of event and the shorter holds asked for, inside the envelope.
TEST(DynoDesign, DriveProgramWithoutActuatorMovesKeepsTheOtherEvents) {
  const Envelope env = provisional_envelope();
  TransientOptions o;
  o.seed = 4;
  o.duration_s = 600;
  o.actuator_moves = false;
  o.hold_min_s = 1;
  o.hold_max_s = 6;
  const TransientProgram prog(env, o);
  int tipin = 0, tipout = 0, ramp = 0, act = 0, idle = 0;
  for (const auto& e : prog.events()) {
    idle += e.what.rfind("to idle", 0) == 0;
    tipin += e.what.rfind("tip-in", 0) == 0;
    tipout += e.what.rfind("tip-out", 0) == 0;
    ramp += e.what.rfind("speed ramp", 0) == 0;
    act += e.what.rfind("actuator", 0) == 0;
  }
  EXPECT_EQ(act, 0);
  EXPECT_GT(tipin, 20);
  EXPECT_GT(tipout, 15);
  EXPECT_GT(ramp, 15);
  EXPECT_GT(idle, 8);
  // Holds of 1-6 s plus ramps: more events than the open-loop program's 2-12 s holds give in the same time.
  EXPECT_GT(prog.events().size(), 600 / 6.5);
  for (double t = 0; t <= o.duration_s; t += 0.01) {
    const Command c = prog.command(t);
    ASSERT_GE(c.N_e_rpm, env.N_e_min_rpm - 1e-9);
    ASSERT_LE(c.N_e_rpm, env.N_e_max_rpm + 1e-9);
    ASSERT_LE(c.w_inj_mg, env.fuel_max_mg(c.N_e_rpm) + 1e-9);
    ASSERT_GE(c.w_inj_mg, env.w_inj_overrun_mg - 1e-9);
  }
  o.hold_min_s = 0;
  EXPECT_THROW(TransientProgram(env, o), std::invalid_argument);
}

// Coupled load steps (issue 12 item 2): a share of the tip-ins and tip-outs moves both actuators after the fuel,
// towards the side an airpath controller takes (tip-in: EGR and VGT closing; tip-out: EGR opening, VGT
// closing), so the program holds the closed loop's boost-deficit and overrun corners of the travel, which
// independent actuator moves reach only by chance.
TEST(DynoDesign, CoupledLoadStepsMoveTheActuatorsAfterTheFuelTowardsTheControllersSide) {
  const Envelope env = provisional_envelope();
  TransientOptions o;
  o.seed = 3;
  o.duration_s = 2400;
  const double egr_span = env.u_egr_max_pct - env.u_egr_min_pct, vgt_span = env.u_vgt_max_pct - env.u_vgt_min_pct;
  struct Corners {
    double t_boost_s = 0, t_overrun_s = 0;
  };
  auto corners = [&](const TransientProgram& prog) {
    Corners c;
    for (double t = 0; t <= prog.duration_s(); t += 0.01) {
      const Command k = prog.command(t);
      const double f_lo = env.fuel_min_mg(k.N_e_rpm), f_hi = env.fuel_max_mg(k.N_e_rpm);
      const bool vgt_closing = k.u_vgt_pct <= env.u_vgt_min_pct + 0.3 * vgt_span;
      if (k.w_inj_mg >= f_lo + 0.5 * (f_hi - f_lo) && vgt_closing && k.u_egr_pct <= env.u_egr_min_pct + 0.3 * egr_span)
        c.t_boost_s += 0.01;
      if (k.w_inj_mg < f_lo && vgt_closing && k.u_egr_pct >= env.u_egr_max_pct - 0.3 * egr_span) c.t_overrun_s += 0.01;
    }
    return c;
  };
  const TransientProgram prog(env, o);
  int load_steps = 0, coupled = 0, checked = 0;
  for (const auto& e : prog.events()) {
    const bool step = e.what.rfind("tip-in", 0) == 0 || e.what.rfind("tip-out", 0) == 0;
    load_steps += step;
    const auto at = e.what.find(", actuators moved ");
    if (at == std::string::npos) continue;
    EXPECT_TRUE(step) << e.what;
    ++coupled;
    double delay = 0, move = 0;
    ASSERT_EQ(std::sscanf(e.what.c_str() + at, ", actuators moved %lf s after it in %lf", &delay, &move), 2) << e.what;
    EXPECT_GE(delay, o.coupled_delay_min_s - 1e-9);
    EXPECT_LE(delay, o.coupled_delay_max_s + 0.005);
    EXPECT_GE(move, o.coupled_move_min_s - 0.005);
    EXPECT_LE(move, o.coupled_move_max_s + 0.005);
    // Until the delay is over the actuators keep their offsets from the baseline (where neither position is
    // clamped at a travel end: the baseline moves with the fuel).
    if (delay < 0.1) continue;
    const Command a = prog.command(e.t_s), b = prog.command(e.t_s + delay - 0.05);
    auto free = [&](const Command& c) {
      return c.u_egr_pct > env.u_egr_min_pct && c.u_egr_pct < env.u_egr_max_pct && c.u_vgt_pct > env.u_vgt_min_pct &&
             c.u_vgt_pct < env.u_vgt_max_pct;
    };
    if (!free(a) || !free(b)) continue;
    ++checked;
    EXPECT_NEAR(a.u_egr_pct - env.u_egr_base_pct(a.N_e_rpm, a.w_inj_mg), b.u_egr_pct - env.u_egr_base_pct(b.N_e_rpm, b.w_inj_mg), 1e-6)
        << e.what;
    EXPECT_NEAR(a.u_vgt_pct - env.u_vgt_base_pct(a.N_e_rpm, a.w_inj_mg), b.u_vgt_pct - env.u_vgt_base_pct(b.N_e_rpm, b.w_inj_mg), 1e-6)
        << e.what;
  }
  EXPECT_GT(coupled, 0.35 * load_steps);
  EXPECT_LT(coupled, 0.65 * load_steps);
  EXPECT_GT(checked, 5);
  const Corners with = corners(prog);
  o.coupled_step_share = 0;  // the program before the coupled steps
  const TransientProgram plain(env, o);
  for (const auto& e : plain.events()) EXPECT_EQ(e.what.find("actuators moved"), std::string::npos) << e.what;
  const Corners without = corners(plain);
  // (High load with both closing is also where the baseline EGR is low and an independent VGT move closes it.)
  EXPECT_GT(with.t_boost_s, 1.3 * without.t_boost_s) << "high load with EGR and VGT closing: " << with.t_boost_s << " s against "
                                                    << without.t_boost_s << " s";
  EXPECT_GT(with.t_overrun_s, 2 * without.t_overrun_s) << "overrun with EGR opening and VGT closing: " << with.t_overrun_s
                                                        << " s against " << without.t_overrun_s << " s";
  // Every load step coupled: still inside the envelope at every communication step.
  o.coupled_step_share = 1;
  const TransientProgram all(env, o);
  for (double t = 0; t <= o.duration_s; t += 0.01) {
    const Command c = all.command(t);
    ASSERT_TRUE(inside_envelope(env, c)) << "t = " << t << " s";
  }
}

// The closed-loop drive program's speed band and idle share (`dyno --closed-loop-speeds`, `--closed-loop-idle`):
// the start and every speed ramp stay in the band, only idle events leave it (to idle), no idle events at share 0;
// the band of the envelope's own range is the default program, draw for draw; a band too narrow for a speed ramp
// is refused, naming it.
TEST(DynoDesign, SpeedBandAndIdleShareShapeTheDriveProgram) {
  const Envelope env = provisional_envelope();
  TransientOptions o;
  o.seed = 5;
  o.duration_s = 1200;
  o.actuator_moves = false;
  o.hold_min_s = 1;
  o.hold_max_s = 6;
  const TransientProgram plain(env, o);
  TransientOptions whole = o;
  whole.speed_min_rpm = env.N_e_min_rpm;
  whole.speed_max_rpm = env.N_e_max_rpm;
  const TransientProgram same(env, whole);
  ASSERT_EQ(same.events().size(), plain.events().size());
  for (std::size_t i = 0; i < plain.events().size(); ++i) EXPECT_EQ(same.events()[i].what, plain.events()[i].what);

  TransientOptions band = o;
  band.speed_min_rpm = 1200;
  band.speed_max_rpm = 2000;
  band.idle_share = 0;
  const TransientProgram loaded(env, band);
  int ramps = 0, idles = 0;
  for (const auto& e : loaded.events()) {
    idles += e.what.rfind("to idle", 0) == 0;
    if (e.what.rfind("speed ramp to ", 0) != 0) continue;
    ++ramps;
    double to = 0;
    ASSERT_EQ(std::sscanf(e.what.c_str(), "speed ramp to %lf", &to), 1) << e.what;
    EXPECT_GE(to, 1200 - 0.5) << e.what;
    EXPECT_LE(to, std::min(2000.0, env.N_e_max_rpm) + 0.5) << e.what;
  }
  EXPECT_GT(ramps, 10);
  EXPECT_EQ(idles, 0);
  for (double t = 0; t <= band.duration_s; t += 0.1) {
    const double n = loaded.command(t).N_e_rpm;
    ASSERT_GE(n, 1200 - 1e-6) << "t = " << t << " s";
    ASSERT_LE(n, env.N_e_max_rpm + 1e-6) << "t = " << t << " s";
  }
  // Idle events still go to idle (below the band), from which the next speed ramp returns into it.
  band.idle_share = 0.3;
  const TransientProgram with_idle(env, band);
  int idle_events = 0;
  for (const auto& e : with_idle.events()) {
    if (e.what.rfind("to idle", 0) != 0) continue;
    ++idle_events;
    double at = 0;
    ASSERT_EQ(std::sscanf(e.what.c_str(), "to idle at %lf", &at), 1) << e.what;
    EXPECT_LE(at, env.N_e_idle_rpm + 0.5) << e.what;
  }
  EXPECT_GT(idle_events, 10);
  TransientOptions narrow = o;
  narrow.speed_min_rpm = 1700;
  narrow.speed_max_rpm = 2000;
  try {
    const TransientProgram p(env, narrow);
    FAIL() << "a 300 rpm band was taken";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("speed band 1700-2000 rpm"), std::string::npos) << e.what();
  }
}
