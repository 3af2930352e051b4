// VendorEngine.fmu, the second plant (issue 14 item 5), driven through the master's importer as any FMU:
// steady states that make engineering sense over the whole declared range (checked against conservation
// laws and published heavy-duty diesel figures, not against numbers of this model), no NaN anywhere in the
// declared input ranges, a clear fmi2Error on a bad input, and a solver that converges with the step.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "dieselmpc/test_paths.hpp"
#include "dieselmpc/import/fmu.hpp"

namespace ms = dieselmpc::master;

namespace {

std::shared_ptr<ms::Fmu> vendor() {
  static std::shared_ptr<ms::Fmu> fmu = ms::Fmu::load(DMPC_TEST_VENDOR_FMU);
  return fmu;
}

struct Point {
  double N_e, w_inj, u_egr, u_vgt;
};

// Starts an instance at the steady state of `p` (the FMU initializes at the steady state of its inputs).
std::unique_ptr<ms::Instance> at(const Point& p, ms::Instance::LogSink sink = {}) {
  auto in = std::make_unique<ms::Instance>(vendor(), "engine", false, std::move(sink));
  in->setup_experiment(0.0, 100.0);
  in->enter_initialization_mode();
  in->set_real("N_e", p.N_e);
  in->set_real("w_inj", p.w_inj);
  in->set_real("u_egr", p.u_egr);
  in->set_real("u_vgt", p.u_vgt);
  in->exit_initialization_mode();
  return in;
}

std::map<std::string, double> outputs(ms::Instance& in) {
  std::map<std::string, double> o;
  for (const auto& v : in.model_description().variables)
    if (v.causality == "output") o[v.name] = in.get_as_double(v);
  return o;
}

const std::vector<double> kSpeeds{500, 800, 1200, 1600, 2000, 2500};

TEST(VendorEngine, DeclaresTheSameInputsAndOutputsAsDieselAirpathByNameAndUnit) {
  const auto ours = ms::Fmu::load(std::string(DMPC_TEST_FMU_DIR) + "/DieselAirpath.fmu");
  const auto& theirs = vendor()->model_description();
  int compared = 0;
  for (const auto& v : ours->model_description().variables) {
    if (v.causality != "input" && v.causality != "output") continue;
    const ms::ScalarVariable* w = theirs.find(v.name);
    ASSERT_NE(w, nullptr) << v.name;
    EXPECT_EQ(w->causality, v.causality) << v.name;
    EXPECT_EQ(w->type, v.type) << v.name;
    EXPECT_EQ(w->unit, v.unit) << v.name;
    ++compared;
  }
  EXPECT_EQ(compared, 4 + 28);
  // Its own engine: a different range (DieselAirpath: 500-2000 rpm, 1-250 mg).
  EXPECT_EQ(*theirs.find("N_e")->max, 2500.0);
  EXPECT_EQ(*theirs.find("w_inj")->min, 0.0);
  EXPECT_EQ(*theirs.find("w_inj")->max, 150.0);
}

// Torque rises with fuel, boost with load, lambda plausible, mass conserved, fuel consumption as published.
TEST(VendorEngine, SteadyStatesMakeSenseOverTheWholeRange) {
  for (double N : kSpeeds) {
    double M_prev = -1e9, p_prev = 0.0, used_prev = -10.0;
    for (double w : {0.0, 10.0, 30.0, 50.0, 70.0, 90.0, 110.0, 130.0, 150.0}) {
      auto in = at({N, w, 0.0, 50.0});
      const auto o = outputs(*in);
      for (const auto& [name, x] : o) ASSERT_TRUE(std::isfinite(x)) << name << " at " << N << " rpm, " << w << " mg";
      const double used = o.at("w_inj_used");
      EXPECT_LE(used, w + 1e-9);
      // torque rises with the injected fuel (the smoke limiter may hold the fuel, then the torque stays)
      if (used > used_prev + 1.0) {
        EXPECT_GT(o.at("M_e"), M_prev + 1.0) << N << " rpm, " << w << " mg";
      } else {
        EXPECT_NEAR(o.at("M_e"), M_prev, 0.01 * std::abs(M_prev)) << N << " rpm, " << w << " mg";
      }
      M_prev = o.at("M_e");
      used_prev = used;
      // boost never falls with load
      EXPECT_GE(o.at("p_im"), p_prev - 0.05) << N << " rpm, " << w << " mg";
      p_prev = o.at("p_im");
      // steady mass balance: cylinder-out = fresh air + EGR + fuel (independent of how the model gets there)
      EXPECT_NEAR(o.at("W_eo"), o.at("maf") + o.at("W_egr") + o.at("W_f"), 2e-3 * o.at("W_eo")) << N << " " << w;
      EXPECT_NEAR(o.at("W_f"), used * 6 * N / 120.0 / 1000.0, 1e-9);
      // lambda: lean everywhere with the EGR valve closed; at full load within the smoke limits of
      // production heavy-duty diesels (about 1.1-2, Heywood 1988 ch. 15; Guzzella & Onder 2010 ch. 3)
      if (used >= 5.0) {
        EXPECT_GT(o.at("lambda_O"), 1.10) << N << " " << w;
      }
      if (w == 150.0) {
        EXPECT_LT(o.at("lambda_O"), 2.2) << N;
      }
      EXPECT_GE(o.at("p_im"), 95.0);
      EXPECT_LE(o.at("p_im"), 400.0);
      EXPECT_GT(o.at("n_t"), 1000.0) << "the turbocharger idles, it does not stop: " << N << " " << w;
      EXPECT_LT(o.at("n_t"), 200000.0);
      EXPECT_GT(o.at("T_em"), 290.0);
      EXPECT_LT(o.at("T_em"), 1000.0) << N << " " << w;  // turbine inlet limit of production turbochargers
      EXPECT_GE(o.at("q_main"), 0.0);
      // brake-specific fuel consumption at medium and high load: 190-250 g/kWh for heavy-duty diesels
      // (Heywood 1988 fig. 15-7; best points of current engines about 195-205 g/kWh)
      const double P_kW = o.at("M_e") * N * 2.0 * M_PI / 60.0 / 1000.0;
      if (used >= 60.0 && N >= 1000.0) {
        const double bsfc = o.at("W_f") * 3600.0 / P_kW;
        EXPECT_GT(bsfc, 185.0) << N << " rpm, " << w << " mg";
        EXPECT_LT(bsfc, 250.0) << N << " rpm, " << w << " mg";
      }
    }
    // boost rises with load above idle speeds: full load well above the light-load pressure
    if (N >= 1600) {
      auto light = at({N, 20.0, 0.0, 50.0}), full = at({N, 150.0, 0.0, 50.0});
      EXPECT_GT(full->get_real("p_im"), light->get_real("p_im") + 50.0) << N;
    }
  }
  // the engine's size: peak torque and rated power of a 7.2 L heavy-duty engine (about 1000-1300 N.m, 220-320 kW)
  auto rated = at({2500, 150, 0, 50});
  const double P_rated_kW = rated->get_real("M_e") * 2500 * 2 * M_PI / 60 / 1000;
  EXPECT_GT(P_rated_kW, 220.0);
  EXPECT_LT(P_rated_kW, 320.0);
  auto peak = at({1600, 150, 0, 30});
  EXPECT_GT(peak->get_real("M_e"), 1000.0);
  EXPECT_LT(peak->get_real("M_e"), 1350.0);
}

TEST(VendorEngine, EgrRaisesTheEgrRateAndLowersTheIntakeOxygen) {
  for (double N : {800.0, 1200.0, 1600.0, 2000.0, 2500.0})
    for (double w : {20.0, 50.0, 80.0}) {
      auto closed = at({N, w, 0.0, 15.0}), open = at({N, w, 50.0, 15.0});
      EXPECT_NEAR(closed->get_real("chi_egr"), 0.0, 1e-9);
      EXPECT_GT(open->get_real("chi_egr"), 5.0) << N << " " << w;
      EXPECT_LT(open->get_real("x_O_im"), closed->get_real("x_O_im") - 0.005) << N << " " << w;
      EXPECT_LT(open->get_real("lambda_O"), closed->get_real("lambda_O")) << N << " " << w;
      EXPECT_LT(open->get_real("maf"), closed->get_real("maf")) << N << " " << w;
    }
  // closing the VGT raises the exhaust back pressure (what drives the EGR)
  auto vgt_open = at({1600, 60, 30, 90}), vgt_closed = at({1600, 60, 30, 10});
  EXPECT_GT(vgt_closed->get_real("p_em"), vgt_open->get_real("p_em") + 20.0);
}

// The smoke limiter: a tip-in from light load at low speed is cut to the boost-compensated limit.
TEST(VendorEngine, SmokeLimiterCutsATipInAndReleasesAsBoostBuilds) {
  auto in = at({1200, 20, 0, 40});
  in->set_real("w_inj", 150);
  ASSERT_EQ(in->do_step(0.0, 0.05), fmi2OK);
  EXPECT_TRUE(in->get_boolean("smoke_limiter_active"));
  const double first = in->get_real("w_inj_used");
  EXPECT_LT(first, 100.0);
  EXPECT_NEAR(first, in->get_real("w_inj_smoke_max"), 1e-9);
  EXPECT_GT(in->get_real("lambda_O"), 1.10);
  for (int k = 1; k < 100; ++k) ASSERT_EQ(in->do_step(0.05 * k, 0.05), fmi2OK);
  EXPECT_GT(in->get_real("w_inj_used"), first + 10.0);  // boost built up, more fuel allowed
  EXPECT_DOUBLE_EQ(in->get_real("w_inj_requested"), 150.0);
}

// Random input sequences over the declared ranges (jumps between the extremes included): every output
// stays finite after every step of a co-simulation at 0.05 s.
TEST(VendorEngine, NoNanAnywhereInTheDeclaredInputRanges) {
  std::mt19937 rng(20261220);
  const auto& md = vendor()->model_description();
  std::vector<std::pair<double, double>> range;
  for (const char* name : {"N_e", "w_inj", "u_egr", "u_vgt"}) range.emplace_back(*md.find(name)->min, *md.find(name)->max);
  for (int run = 0; run < 6; ++run) {
    auto in = at({range[0].first, range[1].first, range[2].first, range[3].first});
    for (int k = 0; k < 400; ++k) {
      if (k % 10 == 0) {
        const char* names[] = {"N_e", "w_inj", "u_egr", "u_vgt"};
        for (int i = 0; i < 4; ++i) {
          std::uniform_real_distribution<double> d(range[i].first, range[i].second);
          const double x = (rng() % 4 == 0) ? (rng() % 2 ? range[i].first : range[i].second) : d(rng);
          in->set_real(names[i], x);
        }
      }
      ASSERT_EQ(in->do_step(0.05 * k, 0.05), fmi2OK) << "run " << run << " step " << k;
      for (const auto& [name, x] : outputs(*in)) ASSERT_TRUE(std::isfinite(x)) << name << " run " << run << " step " << k;
    }
  }
}

TEST(VendorEngine, RefusesANonFiniteInputWithAnErrorNamingItAndKeepsRunning) {
  std::vector<std::string> log;
  auto in = at({1500, 60, 20, 50}, [&](const std::string&, fmi2Status, const std::string&, const std::string& m) {
    log.push_back(m);
  });
  const double p_before = in->get_real("p_im");
  for (double bad : {NAN, INFINITY, -INFINITY}) {
    log.clear();
    try {
      in->set_real("w_inj", bad);
      ADD_FAILURE() << "accepted " << bad;
    } catch (const ms::FmuError& e) {
      EXPECT_EQ(e.status(), fmi2Error);
    }
    ASSERT_FALSE(log.empty());
    EXPECT_NE(log.back().find("w_inj"), std::string::npos) << log.back();
    EXPECT_NE(log.back().find("not a finite number"), std::string::npos) << log.back();
  }
  // the refused call changed nothing: the engine runs on at its inputs
  ASSERT_EQ(in->do_step(0.0, 0.05), fmi2OK);
  EXPECT_NEAR(in->get_real("p_im"), p_before, 0.05);
  EXPECT_DOUBLE_EQ(in->get_real("w_inj_requested"), 60.0);
  // fixed parameters cannot change after initialization; out-of-range parameters are refused before
  EXPECT_THROW(in->set_real("solver_step", 5e-4), ms::FmuError);
  ms::Instance fresh(vendor(), "fresh");
  EXPECT_THROW(fresh.set_real("solver_step", 0.1), ms::FmuError);
}

TEST(VendorEngine, ClampsAnOutOfRangeInputWithOneWarningPerExcursion) {
  std::vector<std::string> warnings;
  auto in = at({1500, 60, 0, 50}, [&](const std::string&, fmi2Status s, const std::string&, const std::string& m) {
    if (s == fmi2Warning) warnings.push_back(m);
  });
  in->set_real("w_inj", -1e-12);  // what a controller may send at zero demand
  for (int k = 0; k < 5; ++k) ASSERT_LE(in->do_step(0.05 * k, 0.05), fmi2Warning);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_NE(warnings[0].find("w_inj"), std::string::npos) << warnings[0];
  EXPECT_DOUBLE_EQ(in->get_real("w_inj_used"), 0.0);
  in->set_real("N_e", 3000);
  ASSERT_LE(in->do_step(0.25, 0.05), fmi2Warning);
  EXPECT_DOUBLE_EQ(in->get_real("N_e_used"), 2500.0);
  EXPECT_EQ(warnings.size(), 2u);
}

// The fixed-step solver converges: a tip-in run at the communication steps a tool picks (0.02, 0.05, 0.16 s)
// ends at the same state within a small fraction of the change.
TEST(VendorEngine, TipInIsIndependentOfTheCommunicationStep) {
  std::vector<double> p_im, n_t;
  for (double h : {0.02, 0.05, 0.16}) {
    auto in = at({1400, 20, 20, 40});
    in->set_real("w_inj", 120);
    in->set_real("u_egr", 5);
    const int steps = static_cast<int>(std::lround(4.8 / h));
    for (int k = 0; k < steps; ++k) ASSERT_EQ(in->do_step(k * h, h), fmi2OK);
    p_im.push_back(in->get_real("p_im"));
    n_t.push_back(in->get_real("n_t"));
  }
  auto start = at({1400, 20, 20, 40});
  const double dp = p_im[1] - start->get_real("p_im");
  EXPECT_GT(dp, 20.0);  // the tip-in builds boost
  for (double p : p_im) EXPECT_NEAR(p, p_im[1], 0.01 * dp);
  for (double n : n_t) EXPECT_NEAR(n, n_t[1], 0.01 * std::abs(n_t[1]));
}

}  // namespace
