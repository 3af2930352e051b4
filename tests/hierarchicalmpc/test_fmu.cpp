// The HierarchicalMPC FMU through its FMI 2.0 C API, loaded by the master's importer (dlopen of the built
// .so): declared interface and dependencies, the tunings' .ssv files against the SSP schema, lifecycle,
// baseline = look-up targets with the fuel passed through, the EMPC lowering its NOx-priced cost, the
// communication-step rule, FMU state round trips, bad files and parameters as fmi2Error, and the closed loop
// with the DieselAirpath FMU through the master (plant -> controller -> plant).
#include <gtest/gtest.h>
#include "dieselmpc/test_paths.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "dieselmpc/algorithm/execution.hpp"
#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/import/fmu.hpp"
#include "dieselmpc/md/xml_io.hpp"
#include "dieselmpc/lpv/lpv_file.hpp"
#include "dieselmpc/hierarchicalmpc/airpath_parameters.hpp"
#include "dieselmpc/hierarchicalmpc/airpath_tuning.hpp"
#include "dieselmpc/hierarchicalmpc/empc.hpp"
#include "dieselmpc/hierarchicalmpc/reference/plant_lpv.hpp"
#include "dieselmpc/system/ssp.hpp"
#include "dieselmpc/system/system.hpp"

namespace fs = std::filesystem;
namespace hm = dieselmpc::hierarchicalmpc;
namespace ms = dieselmpc::master;

namespace {

const fs::path kFmuDir = DMPC_TEST_FMU_DIR "/HierarchicalMPC";
const fs::path kCalibration = DMPC_TEST_RESOURCES_DIR "/calibration/baseline_calibration.csv";
const fs::path kTunings = DMPC_TEST_RESOURCES_DIR "/hierarchicalmpc";

// A per-process scratch folder with the LPV table the FMU reads (written with the library's writer).
struct Scratch {
  fs::path dir;
  fs::path lpv;
  hm::LpvTable table;
  Scratch() {
    dir = fs::temp_directory_path() / ("hmpc_fmu_test_" + std::to_string(::getpid()));
    fs::create_directories(dir);
    table = hm::reference::plant_linearised_table({1100, 1300, 1500, 1700, 1850}, {75, 100, 125, 150, 175, 200}, kCalibration.string(),
                                                  DMPC_TEST_RESOURCES_DIR "/dieselairpath/engine_parameters.txt");
    lpv = dir / "lpv_tables.txt";
    hm::write_lpv_table_file(lpv.string(), table);
  }
  ~Scratch() {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
};
Scratch& scratch() {
  static Scratch s;
  return s;
}

std::shared_ptr<ms::Fmu> mpc_fmu() {
  static std::shared_ptr<ms::Fmu> f = ms::Fmu::load_extracted(kFmuDir, "HierarchicalMPC");
  return f;
}

// One instance with the test table, inputs at a steady operating point of the plant (1300 rpm, 100 mg).
struct Mpc {
  ms::Instance in;
  explicit Mpc(bool empc = true, const std::string& name = "mpc") : in(mpc_fmu(), name) {
    in.set_string("lpv_file", scratch().lpv.string());
    in.set_boolean("empc_enabled", empc);
  }
  void set_inputs(double N, double w, double p, double chi, double nox, double soot) {
    in.set_real("N_e", N);
    in.set_real("w_inj_trg", w);
    in.set_real("p_im", p);
    in.set_real("chi_egr", chi);
    in.set_real("NOx", nox);
    in.set_real("soot", soot);
  }
  void init(double t0 = 0) {
    in.setup_experiment(t0);
    in.enter_initialization_mode();
    in.exit_initialization_mode();
  }
  double r(const std::string& n) { return in.get_real(n); }
  std::string log() const {
    std::string s;
    for (const auto& l : in.recent_log()) s += l + "\n";
    return s;
  }
};

const ms::ScalarVariable& var(const std::string& n) { return mpc_fmu()->variable(n); }

// Steady-state NOx predicted by the table's emissions model at ρ for inputs u = (p_im, chi_egr, w_inj).
double predicted_nox(const hm::LpvTable& t, double N, double w_trg, const Eigen::Vector3d& u) {
  const hm::EmissionsLpvModel m = t.emissions_at(N, w_trg);
  const Eigen::Vector3d ut = (u - m.u_ss).cwiseQuotient(m.sigma_u);
  const Eigen::Matrix2d I_A = Eigen::Matrix2d::Identity() - m.A;
  const Eigen::Vector2d xt = I_A.partialPivLu().solve(m.B * ut);
  return m.x_ss(0) + m.sigma_x(0) * xt(0);
}

}  // namespace

TEST(HierarchicalMpcFmu, DeclaresTheDesignInterface) {
  for (const char* n : {"N_e", "w_inj_trg", "p_im", "chi_egr", "NOx", "soot"})
    EXPECT_EQ(var(n).causality, "input") << n;
  for (const char* n : {"u_egr", "u_vgt", "w_inj_adj", "p_im_trg", "chi_egr_trg", "p_im_adj", "chi_egr_adj",
                        "empc_status", "empc_iterations", "soot_slack", "empc_fallback",
                        "empc_fallback_count", "airpath_ff_status", "airpath_fb_status", "airpath_iterations",
                        "airpath_fallback", "airpath_fallback_count"})
    EXPECT_EQ(var(n).causality, "output") << n;
  for (const char* n : {"empc_enabled", "alpha", "beta", "gamma", "eta", "zeta", "R_p_im", "R_chi_egr", "R_w_inj",
                        "soot_max", "soot_limit_enabled", "N_empc", "N_empc_cost", "Ts_empc", "N_airpath", "Ts_airpath", "lpv_file",
                        "targets_file"})
    EXPECT_EQ(var(n).causality, "parameter") << n;
  EXPECT_EQ(var("empc_status").type, ms::VarType::Integer);
  EXPECT_EQ(var("empc_fallback").type, ms::VarType::Boolean);
  EXPECT_EQ(var("u_vgt").unit, "%");
  EXPECT_EQ(var("w_inj_adj").unit, "mg/stroke");
}

TEST(HierarchicalMpcFmu, CommandsHaveNoDirectFeedthroughSoThePlantLoopIsNoAlgebraicLoop) {
  const auto& md = mpc_fmu()->model_description();
  auto deps_of = [&](const std::string& name) -> std::vector<std::string> {
    const std::size_t idx = var(name).index;
    for (const auto& o : md.outputs)
      if (o.index == idx) {
        EXPECT_TRUE(o.dependencies.has_value()) << name;
        std::vector<std::string> names;
        for (auto d : o.dependencies.value_or(std::vector<unsigned>{})) names.push_back(md.variables[d - 1].name);
        return names;
      }
    ADD_FAILURE() << name << " not in ModelStructure/Outputs";
    return {};
  };
  for (const char* n : {"u_egr", "u_vgt", "empc_status", "soot_slack", "airpath_fallback_count"})
    EXPECT_TRUE(deps_of(n).empty()) << n;
  EXPECT_EQ(deps_of("w_inj_adj"), std::vector<std::string>{"w_inj_trg"});
  for (const char* n : {"p_im_trg", "chi_egr_trg", "p_im_adj", "chi_egr_adj"})
    EXPECT_EQ(deps_of(n), (std::vector<std::string>{"N_e", "w_inj_trg"})) << n;
  // Nothing depends on a measurement.
  for (const auto& o : md.outputs)
    for (auto d : o.dependencies.value_or(std::vector<unsigned>{}))
      for (const char* meas : {"p_im", "chi_egr", "NOx", "soot"}) EXPECT_NE(md.variables[d - 1].name, meas);
}

TEST(HierarchicalMpcFmu, TuningFilesValidateAgainstTheSspSchemaAndSetTheirValues) {
  const fs::path xsd = fs::path(DMPC_TEST_SHARED_DIR) / "ssp-schema" / "SystemStructureParameterValues.xsd";
  if (!fs::exists(xsd)) GTEST_SKIP() << "SSP schema not found: " << xsd;
  for (const char* f : {"baseline.ssv", "empc_a.ssv", "empc_b.ssv", "empc_c.ssv", "empc_d.ssv"}) {
    const auto errors = dieselmpc::md::validate_against_schema(kTunings / f, xsd);
    EXPECT_TRUE(errors.empty()) << f << ": " << ::testing::PrintToString(errors);
  }
  // Read back through the master's .ssv reader: A/B differ in eta only, C/D add the soot limit. The one rule's scale,
  // eta_low = 1.77e-3 (session 14 on the network with memory and its table; docs/hierarchicalmpc.md 9.14), eta_high
  // = 10 eta_low.
  struct Expect {
    const char* file;
    std::string enabled, eta, soot_limit;
  };
  for (const Expect& e : {Expect{"baseline.ssv", "false", "0.001", "false"}, {"empc_a.ssv", "true", "0.00177", "false"},
                          {"empc_b.ssv", "true", "0.0177", "false"}, {"empc_c.ssv", "true", "0.00177", "true"},
                          {"empc_d.ssv", "true", "0.0177", "true"}}) {
    const auto values = ms::parse_ssv(kTunings / e.file);
    auto get = [&](const std::string& n) {
      for (const auto& v : values)
        if (v.name == n) return v.value;
      ADD_FAILURE() << e.file << " has no " << n;
      return std::string();
    };
    EXPECT_EQ(get("empc_enabled"), e.enabled) << e.file;
    EXPECT_EQ(get("eta"), e.eta) << e.file;
    EXPECT_EQ(get("soot_limit_enabled"), e.soot_limit) << e.file;
    // The one rule's prediction horizon (docs/hierarchicalmpc.md 9.11): the cost over 3 N_empc samples in every tuning.
    EXPECT_EQ(std::stoi(get("N_empc_cost")), 3 * std::stoi(get("N_empc"))) << e.file;
    for (const auto& v : values) EXPECT_NO_THROW(var(v.name)) << e.file << ": " << v.name;  // every name exists
  }
}

// The one rule's prediction horizon on the shipped table (docs/hierarchicalmpc.md 9.11): N_empc_cost is the smallest
// multiple of N_empc at which the EMPC's NOx price of a held target move (the model's NOx response summed over the
// cost's samples, with the airpath lag the EMPC predicts) does not contradict the sign of the same model's settled
// NOx gain at >= 95 % of the table's points, for p_im, chi_egr and fuel alike (a point whose gain the fit set to zero
// has a zero price: it does not mislead the EMPC, so it counts as agreeing; the strict count without those points is
// printed beside it). Written from the table's matrices, not the EMPC.
TEST(HierarchicalMpcFmu, TuningsPredictionHorizonIsTheRulesOnTheShippedTable) {
  const std::string path = std::string(DMPC_TEST_RESOURCES_DIR) + "/lpv/lpv_tables.txt";
  if (!fs::exists(path)) GTEST_SKIP() << path << " not shipped";
  const hm::LpvTable t = hm::read_lpv_table_file(path);
  const auto values = ms::parse_ssv(kTunings / "empc_b.ssv");
  int N = 0, Np = 0;
  for (const auto& v : values) {
    if (v.name == "N_empc") N = std::stoi(v.value);
    if (v.name == "N_empc_cost") Np = std::stoi(v.value);
  }
  ASSERT_GT(N, 0);
  const int steps = hm::airpath_steps_per_sample(t);
  // Per input: the points whose summed response over n samples has the settled gain's strict sign (strict), and
  // those plus the points where gain and price are both zero (agree, over all points: count).
  struct Agreement {
    int agree[3] = {0, 0, 0}, count[3] = {0, 0, 0}, strict[3] = {0, 0, 0}, nonzero[3] = {0, 0, 0};
    double worst() const {
      double w = 1;
      for (int c = 0; c < 3; ++c) w = std::min(w, count[c] ? static_cast<double>(agree[c]) / count[c] : 0.0);
      return w;
    }
    std::string text() const {
      std::string s;
      for (int c = 0; c < 3; ++c)
        s += std::string(c ? ", " : "") + std::array{"p_im", "chi_egr", "fuel"}[c] + " " + std::to_string(agree[c]) +
             "/" + std::to_string(count[c]) + " (nonzero gains " + std::to_string(strict[c]) + "/" +
             std::to_string(nonzero[c]) + ")";
      return s;
    }
  };
  int zero_gains = 0;
  auto agreement = [&](int n) {
    Agreement r;
    zero_gains = 0;
    for (int c = 0; c < 3; ++c)
      for (int i = 0; i < t.num_speeds(); ++i)
        for (int j = 0; j < t.num_fuels(); ++j) {
          const hm::LpvPoint& pt = t.point(i, j);
          const Eigen::Matrix2d& A = pt.emissions.A;
          const double a = c < 2 ? hm::predicted_airpath_lag(pt.airpath, steps)[c] : 0.0;
          const Eigen::Vector2d b = pt.emissions.B.col(c);
          Eigen::Vector2d x = Eigen::Vector2d::Zero();
          double actual = 0, sum = 0;
          for (int k = 0; k < n; ++k) {
            actual = a * actual + (1 - a);  // the actual input approaching a unit target step
            x = A * x + b * actual;
            sum += x[0];
          }
          const double settled = ((Eigen::Matrix2d::Identity() - A).inverse() * b)[0];
          const bool same_sign = (sum > 0 && settled > 0) || (sum < 0 && settled < 0);
          ++r.count[c];
          if (settled == 0) {
            ++zero_gains;
            r.agree[c] += sum == 0;
            continue;
          }
          ++r.nonzero[c];
          r.strict[c] += same_sign;
          r.agree[c] += same_sign;
        }
    return r;
  };
  const Agreement at_N = agreement(N), at_Np = agreement(Np);
  EXPECT_GE(at_Np.worst(), 0.95) << "N_empc_cost " << Np << ": " << at_Np.text();
  EXPECT_EQ(Np % N, 0);
  for (int m = N; m < Np; m += N)
    EXPECT_LT(agreement(m).worst(), 0.95) << "a smaller multiple meets the rule: " << m << ": " << agreement(m).text();
  // The margin on the shipped table (docs/hierarchicalmpc.md 9.11 quotes these figures).
  const std::string margin = "N " + std::to_string(N) + ": " + at_N.text() + "; N_empc_cost " + std::to_string(Np) +
                             ": " + at_Np.text() + "; zero settled gains: " + std::to_string(zero_gains);
  RecordProperty("sign_agreement", margin);
  std::cout << "sign agreement: " << margin << "\n";
}

TEST(HierarchicalMpcFmu, LifecycleStepTerminateResetAndInitializeAgain) {
  Mpc m;
  m.set_inputs(1300, 100, 150, 10, 500, 1);
  m.init();
  double t = 0;
  for (int k = 0; k < 50; ++k, t += 0.01) ASSERT_EQ(m.in.do_step(t, 0.01), fmi2OK) << m.log();
  EXPECT_EQ(m.in.get_integer("empc_status"), 0);
  EXPECT_EQ(m.in.get_integer("airpath_ff_status"), 0);
  EXPECT_GT(m.in.get_integer("empc_iterations"), 0);
  m.in.terminate();
  m.in.reset();
  m.in.set_string("lpv_file", scratch().lpv.string());
  m.init();
  ASSERT_EQ(m.in.do_step(0, 0.01), fmi2OK) << m.log();
}

TEST(HierarchicalMpcFmu, BaselineGivesTheLookUpTargetsAndPassesTheFuelThrough) {
  // The raw calibration row at a grid point (read as CSV, not through the calibration library).
  const auto csv = dieselmpc::csv::read_csv(kCalibration);
  const auto& N = csv.column("N_e");
  const auto& W = csv.column("w_inj");
  std::size_t row = 0;
  while (row < csv.rows() && !(N[row] == 1300 && W[row] == 100)) ++row;
  ASSERT_LT(row, csv.rows()) << "no (1300 rpm, 100 mg) row in " << kCalibration;
  const double p_trg = csv.column("p_im_trg")[row], chi_trg = csv.column("chi_egr_trg")[row];

  Mpc m(false);
  m.set_inputs(1300, 100, p_trg, chi_trg, 500, 1);
  m.init();
  EXPECT_DOUBLE_EQ(m.r("p_im_trg"), p_trg);
  EXPECT_DOUBLE_EQ(m.r("chi_egr_trg"), chi_trg);
  EXPECT_NEAR(m.r("u_egr"), csv.column("u_egr")[row], 1e-9);  // starts at the calibrated positions
  EXPECT_NEAR(m.r("u_vgt"), csv.column("u_vgt")[row], 1e-9);
  double t = 0;
  for (int k = 0; k < 30; ++k, t += 0.01) {
    const double w = 100 + 20 * std::sin(0.7 * k);  // fuel demand changes every step
    m.in.set_real("w_inj_trg", w);
    EXPECT_EQ(m.r("w_inj_adj"), w) << k;  // feedthrough, exact
    ASSERT_EQ(m.in.do_step(t, 0.01), fmi2OK) << m.log();
    EXPECT_EQ(m.r("w_inj_adj"), w);
    EXPECT_EQ(m.r("p_im_adj"), m.r("p_im_trg"));
    EXPECT_EQ(m.r("chi_egr_adj"), m.r("chi_egr_trg"));
  }
  m.in.set_real("w_inj_trg", 100);
  EXPECT_DOUBLE_EQ(m.r("p_im_adj"), p_trg);
  EXPECT_DOUBLE_EQ(m.r("chi_egr_adj"), chi_trg);
  EXPECT_FALSE(m.in.get_boolean("empc_fallback"));
}

TEST(HierarchicalMpcFmu, EmpcLowersItsNoxPricedCostAndHigherEtaLowersNox) {
  const hm::LpvTable& table = scratch().table;
  const double N = 1300, w = 100;
  Mpc look_up(false);
  look_up.set_inputs(N, w, 150, 10, 500, 1);
  look_up.init();
  const double p_trg = look_up.r("p_im_trg"), chi_trg = look_up.r("chi_egr_trg");
  // The airpath measured at the look-up targets: the reach bias (plant positions vs the model's) is then
  // about zero, as on a plant that sits at the calibrated operating point.
  auto run = [&](double eta) {
    Mpc m(true);
    m.in.set_real("eta", eta);
    m.set_inputs(N, w, p_trg, chi_trg, 500, 1);
    m.init();
    double t = 0;
    for (int k = 0; k < 300; ++k, t += 0.01) EXPECT_EQ(m.in.do_step(t, 0.01), fmi2OK) << m.log();
    EXPECT_EQ(m.in.get_integer("empc_fallback_count"), 0) << m.log();
    return Eigen::Vector4d(m.r("p_im_adj"), m.r("chi_egr_adj"), m.r("w_inj_adj"), m.r("p_im_trg"));
  };
  // The steady-state stage cost of the paper's EMPC (the R term vanishes at steady state), from the
  // parameters' documented defaults and the table's own model.
  auto cost = [&](double eta, const Eigen::Vector3d& u) {
    return 2e-3 * std::pow(p_trg - u(0), 2) + 2e-2 * std::pow(chi_trg - u(1), 2) + 0.2 * (w - u(2)) +
           eta * predicted_nox(table, N, w, u);
  };
  const Eigen::Vector3d u_base(p_trg, chi_trg, w);
  double nox_prev = predicted_nox(table, N, w, u_base);
  for (double eta : {1e-3, 1e-2, 3e-2}) {
    const Eigen::Vector4d r = run(eta);
    const Eigen::Vector3d u(r(0), r(1), r(2));
    EXPECT_EQ(r(3), p_trg);
    EXPECT_LT(cost(eta, u), cost(eta, u_base) - 1e-3) << "eta " << eta;
    const double nox = predicted_nox(table, N, w, u);
    EXPECT_LT(nox, nox_prev) << "eta " << eta << ": u " << u.transpose();  // more NOx penalty, less NOx
    nox_prev = nox;
    EXPECT_GE(u(2), 0.9 * w - 1e-9);
    EXPECT_LE(u(2), w + 1e-9);
  }
}

TEST(HierarchicalMpcFmu, AnyCommunicationStepRunsAndGivesTheSameSamples) {
  // The steps third-party tools pick (0.02, 0.16 s) and others that neither divide nor are multiples of
  // the sample times are legal: the loops run at their own instants inside the steps. With constant
  // inputs the commands at the points all step sizes share (multiples of 2.4 s) are bit-identical.
  std::vector<std::vector<double>> runs;
  std::vector<double> initial;
  for (double h : {0.05, 0.005, 0.01, 0.02, 0.03, 0.08, 0.16, 0.24}) {
    Mpc m;
    m.set_inputs(1300, 100, 150, 10, 500, 1);
    m.init();
    if (initial.empty())
      for (const char* o : {"u_egr", "u_vgt", "w_inj_adj", "p_im_adj", "chi_egr_adj"}) initial.push_back(m.r(o));
    std::vector<double> shared;
    const int calls = static_cast<int>(std::lround(7.2 / h)), per_point = static_cast<int>(std::lround(2.4 / h));
    for (int k = 0; k < calls; ++k) {
      ASSERT_LE(m.in.do_step(k * h, h), fmi2Warning) << h << "\n" << m.log();
      if ((k + 1) % per_point == 0)
        for (const char* o : {"u_egr", "u_vgt", "w_inj_adj", "p_im_adj", "chi_egr_adj"}) shared.push_back(m.r(o));
    }
    ASSERT_EQ(shared.size(), 15u) << h;
    runs.push_back(shared);
    if (h > 0.05) {
      EXPECT_NE(m.log().find("longer than Ts_airpath"), std::string::npos) << h << "\n" << m.log();
    }
  }
  for (std::size_t i = 1; i < runs.size(); ++i) EXPECT_EQ(runs[i], runs[0]) << "run " << i;
  // The commands moved from their initial values: not a comparison of constants. (Not between 2.4 and 7.2 s: with
  // the QP's active-set warm start the loop on constant inputs settles exactly by 2.4 s.)
  EXPECT_NE(std::vector<double>(runs[0].begin(), runs[0].begin() + 5), initial);
}

TEST(HierarchicalMpcFmu, QpSolveTimesAreNoOutputsButLoggedAtTerminate) {
  for (const char* n : {"empc_solve_time", "airpath_solve_time"}) EXPECT_EQ(mpc_fmu()->model_description().find(n), nullptr) << n;
  std::vector<std::string> events;
  ms::Instance in(mpc_fmu(), "timed", true,
                  [&](const std::string&, fmi2Status, const std::string& category, const std::string& msg) {
                    if (category == "logEvents") events.push_back(msg);
                  });
  in.set_string("lpv_file", scratch().lpv.string());
  in.setup_experiment(0);
  in.enter_initialization_mode();
  in.exit_initialization_mode();
  for (int k = 0; k < 10; ++k) ASSERT_EQ(in.do_step(0.05 * k, 0.05), fmi2OK);
  in.terminate();
  const auto it = std::find_if(events.begin(), events.end(),
                               [](const std::string& e) { return e.find("QP solve times") != std::string::npos; });
  ASSERT_NE(it, events.end());
  EXPECT_NE(it->find("EMPC 5 samples"), std::string::npos) << *it;
  EXPECT_NE(it->find("airpath FF + FB 10 samples"), std::string::npos) << *it;
}

TEST(HierarchicalMpcFmu, FmuStateRoundTripInProcessAndSerialized) {
  Mpc m;
  m.set_inputs(1300, 100, 150, 10, 500, 1);
  m.init();
  const std::vector<std::string> outs{"u_egr", "u_vgt", "w_inj_adj", "p_im_adj", "chi_egr_adj", "soot_slack"};
  auto drive = [&](Mpc& x, double t0, int n) {  // varying inputs, as a plant would give
    std::vector<double> trace;
    double t = t0;
    for (int k = 0; k < n; ++k, t += 0.01) {
      x.set_inputs(1300 + 2 * k, 100 + 0.3 * k, 150 + 0.1 * k, 10 - 0.02 * k, 500 + k, 1 + 0.01 * k);
      EXPECT_EQ(x.in.do_step(t, 0.01), fmi2OK);
      for (const auto& o : outs) trace.push_back(x.r(o));
      trace.push_back(x.in.get_integer("empc_iterations"));
      trace.push_back(x.in.get_integer("airpath_iterations"));
    }
    return trace;
  };
  drive(m, 0, 37);
  fmi2FMUstate s = m.in.save_state();
  const std::vector<char> bytes = m.in.serialize_state(s);
  const std::vector<double> first = drive(m, 0.37, 60);
  m.in.restore_state(s);
  EXPECT_EQ(drive(m, 0.37, 60), first);  // bit-identical continuation
  m.in.free_state(s);

  Mpc fresh(true, "fresh");  // another instance, never initialized
  fmi2FMUstate s2 = fresh.in.deserialize_state(bytes);
  fresh.in.restore_state(s2);
  EXPECT_EQ(drive(fresh, 0.37, 60), first);
  fresh.in.free_state(s2);
}

TEST(HierarchicalMpcFmu, BadTableFileIsAnErrorNamingFileAndLine) {
  // A copy of the table with one number of the second point block broken.
  std::ifstream in(scratch().lpv);
  std::stringstream text;
  text << in.rdbuf();
  std::string s = text.str();
  const std::size_t at = s.find("emissions.A", s.find("point 0 1"));
  ASSERT_NE(at, std::string::npos);
  const std::size_t line = std::count(s.begin(), s.begin() + at, '\n') + 1;
  s.replace(at, std::string("emissions.A").size(), "emissions.A 1 x 2 3 #");
  const fs::path bad = scratch().dir / "broken_lpv.txt";
  std::ofstream(bad) << s;

  Mpc m;
  m.in.set_string("lpv_file", bad.string());
  m.in.setup_experiment(0);
  EXPECT_THROW(m.in.enter_initialization_mode(), ms::FmuError);
  EXPECT_NE(m.log().find(bad.string() + ":" + std::to_string(line) + ":"), std::string::npos) << m.log();

  Mpc missing;
  missing.in.set_string("lpv_file", "no_such_table.txt");
  missing.in.setup_experiment(0);
  EXPECT_THROW(missing.in.enter_initialization_mode(), ms::FmuError);
  EXPECT_NE(missing.log().find("lpv_file 'no_such_table.txt': no such file"), std::string::npos) << missing.log();

  // A malformed targets file: a non-number in a data row.
  std::ifstream cin(kCalibration);
  std::stringstream ct;
  ct << cin.rdbuf();
  std::string c = ct.str();
  const std::size_t row = c.find("\n1300,100,");
  ASSERT_NE(row, std::string::npos);
  c.replace(row + 1, 4, "13x0");
  const fs::path bad_cal = scratch().dir / "broken_calibration.csv";
  std::ofstream(bad_cal) << c;
  Mpc cal;
  cal.in.set_string("targets_file", bad_cal.string());
  cal.in.setup_experiment(0);
  EXPECT_THROW(cal.in.enter_initialization_mode(), ms::FmuError);
  EXPECT_NE(cal.log().find(bad_cal.string() + ":" + std::to_string(std::count(c.begin(), c.begin() + row, '\n') + 2)),
            std::string::npos)
      << cal.log();
}

TEST(HierarchicalMpcFmu, BadParametersAreErrorsNamingThem) {
  {  // sample time that is not the table's
    Mpc m;
    m.in.set_real("Ts_empc", 0.2);
    m.in.setup_experiment(0);
    EXPECT_THROW(m.in.enter_initialization_mode(), ms::FmuError);
    EXPECT_NE(m.log().find("EMPC sample_time_s"), std::string::npos) << m.log();
  }
  {  // below the declared minimum: refused by fmi2SetReal
    Mpc m;
    EXPECT_THROW(m.in.set_real("eta", -1), ms::FmuError);
    EXPECT_NE(m.log().find("eta"), std::string::npos) << m.log();
  }
  {  // NaN input
    Mpc m;
    m.init();
    EXPECT_THROW(m.in.set_real("NOx", std::nan("")), ms::FmuError);
  }
}

// Issue 14 item 3: the airpath MPC's weights and rate limits are parameters, with the library's table's names,
// units and minimum, starting at the library's defaults (so every tuning that does not set them is unchanged),
// and they act: an EGR rate limit of 10 %/s holds every EGR move to 0.5 % per 50 ms sample, which the default
// 200 %/s does not on the same run.
TEST(HierarchicalMpcFmu, AirpathWeightsAndRateLimitsAreParametersWithTheLibrarysDefaults) {
  hm::AirpathMpcParameters defaults;
  const auto values = hm::airpath_parameter_values(defaults);
  ASSERT_EQ(values.size(), hm::airpath_parameters().size());
  for (std::size_t k = 0; k < values.size(); ++k) {
    const hm::AirpathParameter& a = hm::airpath_parameters()[k];
    SCOPED_TRACE(a.name);
    const ms::ScalarVariable& v = var(a.name);
    EXPECT_EQ(v.causality, "parameter");
    EXPECT_EQ(v.unit, a.unit);
    ASSERT_TRUE(v.min.has_value());
    EXPECT_EQ(*v.min, a.min);
    ASSERT_TRUE(v.start.has_value());
    EXPECT_EQ(std::stod(*v.start), values[k].second);
    EXPECT_FALSE(v.description.empty());
  }
  EXPECT_EQ(var("rate_u_egr").unit, "%/s");
  auto largest_egr_move = [](double rate_pct_s) {
    Mpc m(false);
    m.in.set_real("rate_u_egr", rate_pct_s);
    m.set_inputs(1300, 100, 120, 5, 500, 1);  // far below the targets: the FB moves both actuators
    m.init();
    double prev = m.r("u_egr"), largest = 0;
    for (int k = 0; k < 40; ++k) {
      EXPECT_EQ(m.in.do_step(0.05 * k, 0.05), fmi2OK) << m.log();
      largest = std::max(largest, std::abs(m.r("u_egr") - prev));
      prev = m.r("u_egr");
    }
    return largest;
  };
  EXPECT_GT(largest_egr_move(200), 0.5 + 1e-6);
  EXPECT_LE(largest_egr_move(10), 0.5 + 1e-9);
  Mpc bad;
  EXPECT_THROW(bad.in.set_real("Q_fb_p_im", -1), ms::FmuError);
}

TEST(HierarchicalMpcFmu, ClosedLoopWithTheAirpathPlantThroughTheMaster) {
  const fs::path plant_fmu = fs::path(DMPC_TEST_FMU_DIR "/DieselAirpath.fmu"), mpc_file = kFmuDir.string() + ".fmu";
  const fs::path ssd = scratch().dir / "closed_loop.ssd";
  std::ofstream(ssd) << R"(<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="closed_loop"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon">
  <ssd:System name="root">
    <ssd:Connectors>
      <ssd:Connector name="N_e" kind="input"><ssc:Real unit="rpm"/></ssd:Connector>
      <ssd:Connector name="w_inj_trg" kind="input"><ssc:Real unit="mg/stroke"/></ssd:Connector>
    </ssd:Connectors>
    <ssd:Elements>
      <ssd:Component name="plant" source=")" + plant_fmu.string() + R"(" type="application/x-fmu-sharedlibrary"/>
      <ssd:Component name="mpc" source=")" + mpc_file.string() + R"(" type="application/x-fmu-sharedlibrary">
        <ssd:ParameterBindings><ssd:ParameterBinding source=")" + (kTunings / "empc_b.ssv").string() + R"("/></ssd:ParameterBindings>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startConnector="N_e" endElement="plant" endConnector="N_e"/>
      <ssd:Connection startConnector="N_e" endElement="mpc" endConnector="N_e"/>
      <ssd:Connection startConnector="w_inj_trg" endElement="mpc" endConnector="w_inj_trg"/>
      <ssd:Connection startElement="mpc" startConnector="w_inj_adj" endElement="plant" endConnector="w_inj"/>
      <ssd:Connection startElement="mpc" startConnector="u_egr" endElement="plant" endConnector="u_egr"/>
      <ssd:Connection startElement="mpc" startConnector="u_vgt" endElement="plant" endConnector="u_vgt"/>
      <ssd:Connection startElement="plant" startConnector="p_im" endElement="mpc" endConnector="p_im"/>
      <ssd:Connection startElement="plant" startConnector="chi_egr" endElement="mpc" endConnector="chi_egr"/>
    </ssd:Connections>
  </ssd:System>
</ssd:SystemStructureDescription>
)";
  const ms::System sys = ms::load_ssd(ssd);  // an algebraic loop would be an error here
  // lpv: "" = the table packed in the FMU (resources/lpv/lpv_tables.txt, identified by `dieselmpc identify`).
  auto run = [&](bool empc, const std::string& lpv) {
    ms::ExecutionOptions options;
    options.stop = 6.0, options.step = 0.01;
    ms::Execution exe(sys, options);
    if (!lpv.empty()) exe.set_parameter("mpc.lpv_file", lpv);
    exe.set_parameter("mpc.empc_enabled", empc ? "true" : "false");
    exe.set_parameter("plant.init_from_inputs", "true");
    exe.set_input("N_e", [](double t) { return t < 3 ? 1700.0 : 1700.0 + 50.0 * std::min(1.0, t - 3); });
    exe.set_input("w_inj_trg", [](double t) { return t < 1 ? 170.0 : 180.0; });  // tip-in at 1 s
    exe.set_input("mpc.NOx", 500.0);
    exe.set_input("mpc.soot", 1.0);
    const auto p = exe.add_signal("plant.p_im"), chi = exe.add_signal("plant.chi_egr");
    const auto p_adj = exe.add_signal("mpc.p_im_adj"), chi_adj = exe.add_signal("mpc.chi_egr_adj");
    const auto w_adj = exe.add_signal("mpc.w_inj_adj"), w_plant = exe.add_signal("plant.w_inj_used");
    const auto fb = exe.add_signal("mpc.airpath_fallback_count"), fe = exe.add_signal("mpc.empc_fallback_count");
    const auto ue = exe.add_signal("mpc.u_egr"), uv = exe.add_signal("mpc.u_vgt");
    const auto af = exe.add_signal("mpc.airpath_ff_status"), ab = exe.add_signal("mpc.airpath_fb_status");
    const auto es = exe.add_signal("mpc.empc_status");
    exe.initialize();
    double worst_p = 0, worst_chi = 0;
    while (exe.step()) {
      EXPECT_DOUBLE_EQ(exe.value(w_plant), exe.value(w_adj));  // controller first: the plant gets this step's fuel
      EXPECT_EQ(exe.value(af), 0);  // every QP solved to optimality
      EXPECT_EQ(exe.value(ab), 0);
      EXPECT_EQ(exe.value(es), 0);
      EXPECT_GE(exe.value(ue), 0);  // actuator limits (EGR 0..100 %, VGT 20..100 % open)
      EXPECT_LE(exe.value(ue), 100);
      EXPECT_GE(exe.value(uv), 20);
      EXPECT_LE(exe.value(uv), 100);
      if (exe.time() > exe.stop_time() - 1.0) {  // after the transients (tip-in at 1 s, speed ramp 3..4 s)
        worst_p = std::max(worst_p, std::abs(exe.value(p) - exe.value(p_adj)));
        worst_chi = std::max(worst_chi, std::abs(exe.value(chi) - exe.value(chi_adj)));
      }
    }
    exe.finish();
    EXPECT_EQ(exe.value(fb), 0) << "empc " << empc;
    EXPECT_EQ(exe.value(fe), 0) << "empc " << empc;
    std::cout << (lpv.empty() ? "identified table, " : "stand-in table, ") << (empc ? "EMPC-B" : "baseline")
              << ": largest tracking error over the last second: p_im " << worst_p << " kPa, chi_egr " << worst_chi
              << " % (final u_egr " << exe.value(ue) << " %, u_vgt " << exe.value(uv) << " %, p_im " << exe.value(p)
              << " / " << exe.value(p_adj) << " kPa, chi_egr " << exe.value(chi) << " / " << exe.value(chi_adj) << " %)\n";
    return std::pair{worst_p, worst_chi};
  };
  // The plant with its default actuator dynamics (EGR overshoot, VGT lag, transport delays). Two seconds after
  // the speed ramp the loop has settled on either table (the stand-in table's airpath models are steady-state
  // finite differences with assumed time constants, plant_lpv.hpp); EMPC-B still moves its targets, with the
  // EGR valve near its limit. Measured: stand-in 0.16 kPa / 0.02 % (baseline), 1.3 kPa / 0.20 % (EMPC-B);
  // identified 0.25 kPa / 0.05 %, 0.53 kPa / 0.24 %. The long runs of tests/systems bound the settled offset.
  auto check = [&](bool empc, const std::string& lpv) {
    const auto [worst_p, worst_chi] = run(empc, lpv);
    EXPECT_LT(worst_p, empc ? 3.0 : 1.0) << (empc ? "EMPC-B" : "baseline");
    EXPECT_LT(worst_chi, empc ? 0.5 : 0.3) << (empc ? "EMPC-B" : "baseline");
  };
  for (bool empc : {false, true}) check(empc, scratch().lpv.string());
  // The identified table packed in the FMU (default lpv_file), when `dieselmpc identify` has shipped one.
  if (fs::exists(kFmuDir / "resources" / "lpv_tables.txt")) {
    for (bool empc : {false, true}) check(empc, "");
  }
}

// The tuning rule on the shipped table (identified on DieselAirpath, for which the defaults were tuned): it keeps
// the defaults (scale 1), every judged point contracting within the rule's bound.
TEST(HierarchicalMpcFmu, AirpathTuningRuleKeepsTheDefaultsOnTheShippedTable) {
  const std::string path = std::string(DMPC_TEST_RESOURCES_DIR) + "/lpv/lpv_tables.txt";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " not shipped";
  const hm::LpvTable t = hm::read_lpv_table_file(path);
  const hm::AirpathMpcParameters defaults;
  const hm::AirpathTuningResult r = hm::choose_airpath_weights(t, defaults);
  EXPECT_TRUE(r.satisfied) << "worst contraction " << r.worst_contraction << " at (" << r.worst_i << ", " << r.worst_j << ")";
  EXPECT_EQ(r.scale, 1.0) << "worst contraction " << r.worst_contraction << " at (" << r.worst_i << ", " << r.worst_j << ")";
  EXPECT_EQ(hm::airpath_parameter_values(r.parameters), hm::airpath_parameter_values(defaults));
  std::size_t judged = 0;
  for (const auto& p : r.points) judged += p.limited ? 0 : 1;
  EXPECT_GT(judged, r.points.size() / 2);
  std::printf("airpath tuning rule on the shipped table: scale %g, worst contraction %.4g at (%d, %d), %zu of %zu points judged\n",
              r.scale, r.worst_contraction, r.worst_i, r.worst_j, judged, r.points.size());
  // A plant with 100 ms of actuator delay the model lacks: the defaults oscillate (the moves grow), the rule
  // slows the feedback by 4 and the loop contracts again.
  hm::AirpathTuningRule slower;
  slower.delay_samples = 2;
  // At 700 rpm / 50 mg (found by value: the grid's indices move when its axes do, e.g. the idle point).
  const auto index_of = [](const std::vector<double>& axis, double v) {
    return static_cast<int>(std::find(axis.begin(), axis.end(), v) - axis.begin());
  };
  const int i700 = index_of(t.speeds_rpm(), 700.0), j50 = index_of(t.fuels_mg(), 50.0);
  ASSERT_LT(i700, t.num_speeds());
  ASSERT_LT(j50, t.num_fuels());
  const hm::AirpathTuningPoint worst = hm::airpath_contraction(t, i700, j50, defaults, slower);
  EXPECT_GT(worst.contraction, 1.0);
  const hm::AirpathTuningResult s = hm::choose_airpath_weights(t, defaults, slower);
  EXPECT_TRUE(s.satisfied) << s.worst_contraction;
  EXPECT_EQ(s.scale, 4.0);
  EXPECT_EQ(s.parameters.R_fb_output, defaults.R_fb_output * 4.0);
}
