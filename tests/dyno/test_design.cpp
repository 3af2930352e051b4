// The two test programs, without running the cell: the steady-state design moves both actuators around
// the baseline at sites inside the envelope; the transient program stays inside the envelope, holds every
// kind of event and is a function of its seed.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>

#include "dyno/design.hpp"
#include "dyno/envelope.hpp"

using namespace dieselmpc::dyno;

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
      EXPECT_GE(p.cmd.w_inj_mg, env.fuel_min_mg(p.cmd.N_e_rpm) - 1e-9);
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
    // Every move is one step (or two, reflected at a travel end) from the baseline.
    for (const auto& p : site) {
      const double de = std::fabs(p.cmd.u_egr_pct - b.cmd.u_egr_pct), dv = std::fabs(p.cmd.u_vgt_pct - b.cmd.u_vgt_pct);
      EXPECT_TRUE(de == 0 || std::fabs(de - 15) < 1e-9 || std::fabs(de - 30) < 1e-9) << p.label();
      EXPECT_TRUE(dv == 0 || std::fabs(dv - 12) < 1e-9 || std::fabs(dv - 24) < 1e-9) << p.label();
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
  std::set<double> loads;
  for (const auto& p : pts) loads.insert(p.load_fraction);
  EXPECT_LT(*loads.begin(), 0.1);
  EXPECT_GT(*loads.rbegin(), 0.95);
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
  o.load_min = 0.9;
  o.load_max = 0.2;
  EXPECT_THROW(steady_state_design(provisional_envelope(), o), std::invalid_argument);
}

TEST(DynoDesign, TransientProgramStaysInTheEnvelopeAndHoldsEveryKindOfEvent) {
  const Envelope env = provisional_envelope();
  TransientOptions o;
  o.seed = 3;
  const TransientProgram prog(env, o);
  int tipin = 0, tipout = 0, ramp = 0, act = 0, overrun = 0;
  for (const auto& e : prog.events()) {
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
  double w_max_rate = 0, n_max_rate = 0, n_lo = 1e9, n_hi = 0;
  Command prev = prog.command(0);
  for (double t = 0.01; t <= 1200; t += 0.01) {
    const Command c = prog.command(t);
    EXPECT_GE(c.N_e_rpm, env.N_e_min_rpm - 1e-9);
    EXPECT_LE(c.N_e_rpm, env.N_e_max_rpm + 1e-9);
    EXPECT_LE(c.w_inj_mg, env.fuel_max_mg(c.N_e_rpm) + 1e-9);
    EXPECT_GE(c.w_inj_mg, env.w_inj_overrun_mg - 1e-9);
    EXPECT_GE(c.u_egr_pct, env.u_egr_min_pct);
    EXPECT_LE(c.u_egr_pct, env.u_egr_max_pct);
    EXPECT_GE(c.u_vgt_pct, env.u_vgt_min_pct);
    EXPECT_LE(c.u_vgt_pct, env.u_vgt_max_pct);
    n_max_rate = std::max(n_max_rate, std::fabs(c.N_e_rpm - prev.N_e_rpm) / 0.01);
    w_max_rate = std::max(w_max_rate, std::fabs(c.w_inj_mg - prev.w_inj_mg) / 0.01);
    n_lo = std::min(n_lo, c.N_e_rpm);
    n_hi = std::max(n_hi, c.N_e_rpm);
    prev = c;
    if (HasFailure()) break;
  }
  EXPECT_LE(n_max_rate, 300 * 1.01) << "dyno ramps are at most 300 rpm/s";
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
