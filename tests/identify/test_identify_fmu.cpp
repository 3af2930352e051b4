// Reduced identifications end to end through the project's FMUs (DieselAirpath + EmissionsPhysics): a 2 × 2
// grid with short records, a failing point among good ones, the mapping errors, and the shipped table
// reproduced point by point, a plant without lambda_O getting the format-2 table.
#include <gtest/gtest.h>
#include "dieselmpc/test_paths.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <tuple>

#include "dieselmpc/identify/grid_identify.hpp"
#include "dieselmpc/identify/command.hpp"
#include "dieselmpc/common/usage_error.hpp"
#include "dieselmpc/calibration/tables.hpp"
#include "dieselmpc/lpv/lpv_file.hpp"
#include "dieselmpc/test_support/in_process_units.hpp"
#include "dieselmpc/test_support/scratch.hpp"

using namespace dieselmpc::identify;
namespace hm = dieselmpc::hierarchicalmpc;

namespace {
// The tests of what identify computes hold a UnitsInProcess: the build's product FMUs run linked into this binary
// (the same adapter and runs, without unpacking and dlopen for every point); ReducedGridEndToEnd and
// CommandWritesIntoItsOutFolderOnly load the real archives.
using dieselmpc::test_support::UnitsInProcess;

// How close the baseline controller holds the targets at the end of the validation's warm-up.
constexpr double kClosedLoopTrackingTol_kPa = 2.0, kClosedLoopTrackingTol_pct = 1.0;

SystemConfig project_fmus() {
  SystemConfig s;
  s.plant_fmu = std::string(DMPC_TEST_FMU_DIR) + "/DieselAirpath.fmu";
  s.emissions_fmu = std::string(DMPC_TEST_FMU_DIR) + "/EmissionsPhysics.fmu";
  return s;
}

// The file name of the emissions FMU in a table's report block ("# emissions FMU: /path/EmissionsNN.fmu").
std::string shipped_emissions_fmu(const std::string& text) {
  const std::string key = "# emissions FMU: ";
  const auto a = text.find(key);
  if (a == std::string::npos) return "EmissionsNN.fmu";
  const auto b = text.find('\n', a);
  return std::filesystem::path(text.substr(a + key.size(), b - a - key.size())).filename().string();
}

std::string shipped_table_path() { return std::string(DMPC_TEST_RESOURCES_DIR) + "/lpv/lpv_tables.txt"; }

GridConfig reduced() {
  GridConfig c;
  c.system = project_fmus();
  c.baseline = load_baseline(std::string(DMPC_TEST_RESOURCES_DIR) + "/calibration", {1000, 1500}, {60, 120}, false);
  c.excitation.settle_s = 2.0;
  c.excitation.record_s = 12.0;
  c.threads = 2;
  c.command = "test_identify reduced";
  return c;
}
}  // namespace

TEST(IdentifyFmu, ReducedGridEndToEnd) {
  const GridConfig cfg = reduced();
  const GridResult r = identify_grid(cfg);
  ASSERT_EQ(r.points.size(), 4u);
  ASSERT_EQ(r.failed(), 0) << r.warnings().front();
  for (const auto& p : r.points) {
    SCOPED_TRACE(describe(p.op));
    // Stable local models, and the one-step residual well below the signals' spread (normalised units: σ = 1).
    EXPECT_LT(p.emissions.spectral_radius, 1.0);
    EXPECT_LT(p.airpath.spectral_radius, 1.0);
    // (0.6: the steady-state gains kept from the holds cost some one-step fit against the plain LS optimum.)
    EXPECT_LT(p.emissions.rms.maxCoeff(), 0.6);
    EXPECT_FALSE(p.emissions.ill_conditioned);
    EXPECT_FALSE(p.airpath.ill_conditioned);
    const auto& B = p.airpath.model.B;
    // Physics the fit must find: opening the EGR valve raises the EGR rate; opening the VGT lowers boost.
    const auto& A = p.airpath.model.A;
    const Eigen::Matrix2d G = (Eigen::Matrix2d::Identity() - A).inverse() * B;  // steady-state gains
    EXPECT_GT(G(1, 0), 0.0) << "d chi_egr / d u_egr";
    EXPECT_LT(G(0, 1), 0.0) << "d p_im / d u_vgt";
    // Fuel raises boost at steady state (more exhaust energy).
    const Eigen::Vector2d Gf = (Eigen::Matrix2d::Identity() - A).inverse() * p.airpath.model.B_f;
    EXPECT_GT(Gf(0), 0.0) << "d p_im / d w_inj";
    EXPECT_EQ(p.airpath.model.w_inj_ss_mg, p.op.w_inj_mg);
    EXPECT_EQ(p.emissions.model.u_ss(2), p.op.w_inj_mg);
  }
  // Written with the LPV library and read back by the controller's reader (radii checked on reading).
  const std::string text = table_file_text(cfg, r);
  std::istringstream in(text);
  const hm::LpvTable t = hm::read_lpv_table(in, "reduced");
  EXPECT_EQ(t.num_speeds(), 2);
  EXPECT_EQ(t.command, "test_identify reduced");
  EXPECT_DOUBLE_EQ(t.sample_time_emissions_s, 0.1);
  EXPECT_DOUBLE_EQ(t.sample_time_airpath_s, 0.05);
  const auto m = t.emissions_at(1500, 120);
  EXPECT_EQ(m.A, r.points[3].emissions.model.A);
  EXPECT_NE(text.find("# 1 1 1500 120"), std::string::npos);
}

TEST(IdentifyFmu, ModelPredictsAnIndependentRecord) {
  const UnitsInProcess in_process;
  // Identify at one point, then predict a record excited with another seed one step ahead: the error stays
  // near the identification residual (the fit generalises, it does not memorise its record).
  GridConfig cfg = reduced();
  cfg.only = {{1, 1}};
  const GridResult r = identify_grid(cfg);
  ASSERT_EQ(r.failed(), 0);
  const auto& fit = r.points[0];
  ExcitationConfig ex = cfg.excitation;
  ex.seed = 99;
  const auto sys = build_identification_system(cfg.system);
  const PointRecord rec = run_point(sys, cfg.system, fit.op, ex);
  const auto& m = fit.airpath.model;
  double se = 0;
  const auto N = rec.airpath.v.rows();
  for (Eigen::Index k = 0; k < N; ++k) {
    const Eigen::Vector2d z = rec.airpath.z.row(k).transpose(), zn = rec.airpath.z.row(k + 1).transpose();
    const Eigen::Vector2d pred = m.z_ss + m.A * (z - m.z_ss) + m.B * (rec.airpath.v.row(k).transpose() - m.v_ss) +
                                 m.B_f * (rec.airpath.w(k) - m.w_inj_ss_mg);
    se += (pred - zn)(0) * (pred - zn)(0);
  }
  const double rms_p = std::sqrt(se / static_cast<double>(N));
  EXPECT_LT(rms_p, 3.0 * fit.airpath.rms(0) + 1e-3);
}

TEST(IdentifyFmu, FailingPointIsNamedAndOthersKept) {
  const UnitsInProcess in_process;
  GridConfig cfg = reduced();
  auto inner = cfg.baseline.positions;
  cfg.baseline.positions = [inner](double n, double w) {
    auto p = inner(n, w);
    if (n == 1500 && w == 60) p.first = 150;  // an EGR position the plant cannot take
    return p;
  };
  cfg.excitation.record_s = 4.0;
  const GridResult r = identify_grid(cfg);
  ASSERT_EQ(r.failed(), 1);
  for (const auto& p : r.points) {
    if (p.op.i == 1 && p.op.j == 0) {
      EXPECT_FALSE(p.ok);
      EXPECT_NE(p.error.find("point (1, 0) N_e 1500 rpm, w_inj 60 mg"), std::string::npos) << p.error;
      ASSERT_TRUE(p.filled_from.has_value());
    } else {
      EXPECT_TRUE(p.ok) << p.error;
    }
  }
  EXPECT_NE(table_file_text(cfg, r).find("FAILED(filled_from_"), std::string::npos);
}

// At 600 rpm / 125 mg with the VGT nearly closed the turbo's slowest mode is ~6 s: the VGT hold has not settled
// after the default 20 s, so it goes on until it has (a note says how long), and fails naming --hold-max only when
// the longest hold is too short.
TEST(IdentifyFmu, SlowHoldGoesOnUntilSettled) {
  GridConfig cfg = reduced();
  cfg.baseline = load_baseline(std::string(DMPC_TEST_RESOURCES_DIR) + "/calibration", {600}, {125}, false);
  cfg.excitation.settle_s = 10.0;
  cfg.excitation.record_s = 4.0;
  ASSERT_EQ(cfg.excitation.hold_s, 20.0);
  const GridResult r = identify_grid(cfg);
  ASSERT_EQ(r.failed(), 0) << r.warnings().front();
  const auto& notes = r.points.front().plant_notes;
  ASSERT_EQ(notes.size(), 1u);
  EXPECT_NE(notes.front().find("the VGT hold at"), std::string::npos) << notes.front();
  EXPECT_NE(notes.front().find("s to settle (--hold 20 s)"), std::string::npos) << notes.front();
  EXPECT_LT(r.points.front().airpath.spectral_radius, 1.0);

  cfg.excitation.hold_max_s = cfg.excitation.hold_s;  // no extension: the pre-extension behaviour
  const GridResult f = identify_grid(cfg);
  ASSERT_EQ(f.failed(), 1);
  EXPECT_NE(f.points.front().error.find("did not settle in the VGT hold"), std::string::npos) << f.points.front().error;
  EXPECT_NE(f.points.front().error.find("lengthen --hold-max"), std::string::npos) << f.points.front().error;
}

// The default grid is the calibration's plus the cycles' warm idle: 600 rpm and the fuel of zero torque there
// (the cycle driver's fuel at idle), so the WHTC's idle is a grid point, not an interpolation between 500/700 rpm
// and 1/25 mg. Axes given explicitly are taken as they are.
TEST(IdentifyFmu, DefaultGridHoldsTheCyclesIdlePoint) {
  const std::string dir = std::string(DMPC_TEST_RESOURCES_DIR) + "/calibration";
  const Baseline b = load_baseline(dir, {}, {}, false);
  const auto cal = dieselmpc::calibrate::BaselineCalibration::load(std::filesystem::path(dir) / "baseline_calibration.csv");
  const auto map = dieselmpc::calibrate::TorqueFuelMap::load(std::filesystem::path(dir) / "torque_fuel_map.csv");
  EXPECT_EQ(b.N_e_rpm.size(), cal.N_e_axis_rpm().size() + 1);
  EXPECT_EQ(b.w_inj_mg.size(), cal.w_inj_axis_mg().size() + 1);
  EXPECT_TRUE(std::is_sorted(b.N_e_rpm.begin(), b.N_e_rpm.end()));
  EXPECT_TRUE(std::is_sorted(b.w_inj_mg.begin(), b.w_inj_mg.end()));
  ASSERT_NE(std::find(b.N_e_rpm.begin(), b.N_e_rpm.end(), 600.0), b.N_e_rpm.end());
  // The added fuel line is the one where the torque map gives zero torque at 600 rpm.
  std::vector<double> added;
  for (double w : b.w_inj_mg)
    if (std::find(cal.w_inj_axis_mg().begin(), cal.w_inj_axis_mg().end(), w) == cal.w_inj_axis_mg().end()) added.push_back(w);
  ASSERT_EQ(added.size(), 1u);
  EXPECT_NEAR(map.torque_Nm(600.0, added.front()), 0.0, 1e-6);
  EXPECT_GT(added.front(), 1.0);
  EXPECT_LT(added.front(), 25.0);
  const Baseline given = load_baseline(dir, {500, 700}, {1, 25}, false);
  EXPECT_EQ(given.N_e_rpm, (std::vector<double>{500, 700}));
  EXPECT_EQ(given.w_inj_mg, (std::vector<double>{1, 25}));
}

TEST(IdentifyFmu, MappingErrorsNameRoleAndVariable) {
  const UnitsInProcess in_process;
  SystemConfig s = project_fmus();
  add_name_mapping(s, "p_im=p_intake");
  try {
    build_identification_system(s);
    FAIL() << "no error";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("no variable 'p_intake' for the role 'p_im'"), std::string::npos) << e.what();
  }
  EXPECT_THROW(add_name_mapping(s, "boost=p_im"), std::invalid_argument);
  SystemConfig t = project_fmus();
  add_connection(t, "T_1=no_such_output");
  EXPECT_THROW(build_identification_system(t), std::exception);
  // A mapping onto the names the FMU really has (identity) works.
  SystemConfig u = project_fmus();
  add_name_mapping(u, "chi_egr=chi_egr");
  add_connection(u, "N_e=N_e_used");
  EXPECT_NO_THROW(build_identification_system(u));
}

TEST(IdentifyFmu, ShippedTableIsReproducedAtSamplePoints) {
  const UnitsInProcess in_process;
  const std::string path = shipped_table_path();
  if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " not shipped yet";
  const hm::LpvTable shipped = hm::read_lpv_table_file(path);
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  const std::string text = ss.str();
  // The shipped table names the emissions FMU and the baseline that made it; this test re-runs the default
  // command's settings with that FMU of this build.
  GridConfig cfg;
  cfg.system = project_fmus();
  cfg.system.emissions_fmu = std::string(DMPC_TEST_FMU_DIR) + "/" + shipped_emissions_fmu(text);
  cfg.baseline = load_baseline(std::string(DMPC_TEST_RESOURCES_DIR) + "/calibration", {}, {},
                               text.find("# baseline: provisional") != std::string::npos);
  ASSERT_EQ(cfg.baseline.N_e_rpm, shipped.speeds_rpm()) << "the calibration grid changed: regenerate the table";
  ASSERT_EQ(cfg.baseline.w_inj_mg, shipped.fuels_mg());
  cfg.only = {{4, 5}, {8, 10}};
  const GridResult r = identify_grid(cfg);
  ASSERT_EQ(r.failed(), 0);
  // The shipped table is made by this plant build (regenerated in issue 12 after the exact actuator solution).
  const double coefficient_tol = 1e-9;
  for (const auto& p : r.points) {
    SCOPED_TRACE(describe(p.op));
    const auto& s = shipped.point(p.op.i, p.op.j);
    EXPECT_LT((s.emissions.A - p.emissions.model.A).cwiseAbs().maxCoeff(), coefficient_tol);
    EXPECT_LT((s.emissions.B - p.emissions.model.B).cwiseAbs().maxCoeff(), coefficient_tol);
    EXPECT_LT((s.airpath.A - p.airpath.model.A).cwiseAbs().maxCoeff(), coefficient_tol);
    EXPECT_LT((s.airpath.B - p.airpath.model.B).cwiseAbs().maxCoeff(), coefficient_tol);
    EXPECT_LT((s.airpath.B_f - p.airpath.model.B_f).cwiseAbs().maxCoeff(), coefficient_tol);
    EXPECT_LT((s.emissions.x_ss - p.emissions.model.x_ss).cwiseAbs().maxCoeff(), 1e-6);
    // Format 3: the point's λ_ss is the plant's λ_O at its settled baseline.
    if (shipped.soot_lambda) {
      EXPECT_NEAR(s.emissions.lambda_ss, p.lambda_ss, 1e-9 * s.emissions.lambda_ss);
    }
  }
  if (shipped.soot_lambda) {
    EXPECT_EQ(text.rfind("dieselmpc-lpv 3\n", 0), 0u);
  }
}

#include "dieselmpc/identify/validation.hpp"
#include "dieselmpc/hierarchicalmpc/empc.hpp"

namespace {
// The WHTC validation on this build's FMUs and the shipped calibration; tests set duration, warm-up, controller.
ValidationConfig whtc_validation_config() {
  ValidationConfig vc;
  vc.system = project_fmus();
  vc.calibration_dir = std::string(DMPC_TEST_RESOURCES_DIR) + "/calibration";
  return vc;
}
}  // namespace

TEST(IdentifyFmu, WhtcValidationConvergesToTheLpvFixedPointDuringWarmup) {
  const UnitsInProcess in_process;
  // The shipped table against the co-simulation over the first 30 s of the WHTC after a 20 s warm-up that
  // holds the first record (idle, between grid points). Over the warm-up the inputs are constant, so each
  // free-running LPV model must sit at its own fixed point at that ρ, computed here by hand from the
  // interpolated matrices: z* = z_ss + (I − A)⁻¹ [B (v − v_ss) + B_f (w − w_ss)] and, for the emissions
  // model fed the co-simulation's values, x* = x_ss + σ_x ∘ (I − Ã)⁻¹ B̃ ũ. (Off the grid these differ from
  // the plant's steady state: that is the interpolation error of the LPV model, part of what the
  // validation measures.)
  const std::string path = shipped_table_path();
  if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " not shipped yet";
  const hm::LpvTable table = hm::read_lpv_table_file(path);
  ValidationConfig vc = whtc_validation_config();
  vc.duration_s = 30;
  vc.warmup_s = 20;
  const ValidationResult v = validate_on_whtc(table, vc);
  const auto& t = v.trace;
  ASSERT_EQ(t.t_s.size(), 301u);
  ASSERT_EQ(t.t_air_s.size(), 601u);
  const double N = t.N_e.front(), w = t.w_inj.front();
  const auto a = table.airpath_at(N, w);
  const Eigen::Vector2d vv(t.u_egr.front(), t.u_vgt.front());
  const Eigen::Vector2d zs =
      a.z_ss + (Eigen::Matrix2d::Identity() - a.A).inverse() * (a.B * (vv - a.v_ss) + a.B_f * (w - a.w_inj_ss_mg));
  EXPECT_NEAR(t.p_im_lpv.front(), zs(0), 1e-4 * zs(0));
  EXPECT_NEAR(t.chi_lpv.front(), zs(1), 1e-4 * std::max(1.0, std::abs(zs(1))));
  const auto m = table.emissions_at(N, w);
  const Eigen::Vector3d ut = (Eigen::Vector3d(t.p_im.front(), t.chi.front(), w) - m.u_ss).cwiseQuotient(m.sigma_u);
  // The output adds the format-3 terms at the reading's own airpath (the state's input).
  const Eigen::Vector2d xs = hm::emissions_output(
      m, m.x_ss + m.sigma_x.cwiseProduct((Eigen::Matrix2d::Identity() - m.A).inverse() * m.B * ut),
      Eigen::Vector3d(t.p_im.front(), t.chi.front(), w));
  EXPECT_NEAR(t.nox_lpv_act.front(), xs(0), 1e-4 * std::max(1.0, std::abs(xs(0))));
  EXPECT_NEAR(t.soot_lpv_act.front(), xs(1), 1e-4 * std::max(1.0, std::abs(xs(1))));
  // The lagged-targets reading (the EMPC's predicted airpath lag): its inputs approach the targets with the poles
  // of A_air² at ρ, so after the warm-up's 200 samples it sits at the fixed point of the targets' inputs.
  const Eigen::Vector2d lag = hm::predicted_airpath_lag(a, hm::airpath_steps_per_sample(table));
  ASSERT_LT(std::pow(lag.maxCoeff(), 200.0), 1e-6) << "the lag has not died out over the warm-up";
  const Eigen::Vector3d ug = (Eigen::Vector3d(t.p_im_trg.front(), t.chi_trg.front(), w) - m.u_ss).cwiseQuotient(m.sigma_u);
  const Eigen::Vector2d xg = hm::emissions_output(
      m, m.x_ss + m.sigma_x.cwiseProduct((Eigen::Matrix2d::Identity() - m.A).inverse() * m.B * ug),
      Eigen::Vector3d(t.p_im_trg.front(), t.chi_trg.front(), w));
  EXPECT_NEAR(t.nox_lpv_lag.front(), xg(0), 1e-4 * std::max(1.0, std::abs(xg(0))));
  EXPECT_NEAR(t.soot_lpv_lag.front(), xg(1), 1e-4 * std::max(1.0, std::abs(xg(1))));
  // The chained reading (the emissions model fed the airpath model's own free run) sits at the emissions fixed point
  // of the airpath model's fixed point zs.
  const Eigen::Vector3d uc = (Eigen::Vector3d(zs(0), zs(1), w) - m.u_ss).cwiseQuotient(m.sigma_u);
  const Eigen::Vector2d xc = hm::emissions_output(
      m, m.x_ss + m.sigma_x.cwiseProduct((Eigen::Matrix2d::Identity() - m.A).inverse() * m.B * uc),
      Eigen::Vector3d(zs(0), std::clamp(zs(1), 0.0, 100.0), w));
  EXPECT_NEAR(t.nox_lpv_air.front(), xc(0), 1e-4 * std::max(1.0, std::abs(xc(0))));
  EXPECT_NEAR(t.soot_lpv_air.front(), xc(1), 1e-4 * std::max(1.0, std::abs(xc(1))));
  EXPECT_EQ(t.nox_lpv_air.size(), t.t_s.size());
  for (double e : {v.mae_nox_trg, v.mae_nox_act, v.mae_nox_lag, v.mae_soot_trg, v.mae_soot_act, v.mae_soot_lag,
                   v.mae_nox_air, v.mae_soot_air, v.mae_p_im, v.mae_chi})
    EXPECT_TRUE(std::isfinite(e));
  EXPECT_GT(v.mean_nox, 0.0);
  EXPECT_EQ(validation_figure(v).panels.size(), 4u);
}
TEST(IdentifyFmu, ClosedLoopValidationTracksTheTargetsWithTheBaselineController) {
  const UnitsInProcess in_process;
  // The paper's Fig. 8 setting: the co-simulation under the HierarchicalMPC FMU in its baseline tuning
  // (empc_enabled = false), on the shipped table. Over the 20 s warm-up at the WHTC's first record the
  // controller must bring p_im and chi_egr to the look-up targets, which the look-up positions alone reach
  // only where the calibration was solved (at grid points; the first record lies between them). The LPV
  // airpath model is driven by the commands the plant received, which are the controller's, not the
  // look-up positions.
  const std::string path = shipped_table_path();
  if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " not shipped yet";
  const hm::LpvTable table = hm::read_lpv_table_file(path);
  ValidationConfig vc = whtc_validation_config();
  vc.duration_s = 10;
  // 30 s: from the look-up positions of the unshifted targets, 3 %-points of chi_egr at idle take the baseline
  // controller ~22 s on the table with the idle grid point (its idle airpath model is the measured one).
  vc.warmup_s = 30;
  vc.table_file = path;
  vc.controller.fmu = std::string(DMPC_TEST_FMU_DIR) + "/HierarchicalMPC.fmu";
  vc.controller.ssv = std::string(DMPC_TEST_RESOURCES_DIR) + "/hierarchicalmpc/baseline.ssv";
  const ValidationResult v = validate_on_whtc(table, vc);
  EXPECT_TRUE(v.closed_loop);
  EXPECT_NE(v.description.find("closed loop (HierarchicalMPC.fmu, baseline.ssv)"), std::string::npos) << v.description;
  const auto& t = v.trace;
  ASSERT_EQ(t.t_s.size(), 101u);
  EXPECT_NEAR(t.p_im.front(), t.p_im_trg.front(), kClosedLoopTrackingTol_kPa);
  EXPECT_NEAR(t.chi.front(), t.chi_trg.front(), kClosedLoopTrackingTol_pct);
  // The recorded commands are the controller's, not the look-up positions the open loop would apply.
  ValidationConfig ol = vc;
  ol.controller = {};
  const ValidationResult o = validate_on_whtc(table, ol);
  EXPECT_FALSE(o.closed_loop);
  double diff = 0;
  for (std::size_t k = 0; k < t.u_egr.size(); ++k)
    diff = std::max({diff, std::abs(t.u_egr[k] - o.trace.u_egr[k]), std::abs(t.u_vgt[k] - o.trace.u_vgt[k])});
  EXPECT_GT(diff, 0.1);
  for (double e : {v.mae_nox_trg, v.mae_nox_act, v.mae_soot_trg, v.mae_soot_act, v.mae_p_im, v.mae_chi})
    EXPECT_TRUE(std::isfinite(e));
}

// Issue 14 item 7: the record holds what the plant applied. DieselAirpath clamps its fuel input to 1..250 mg
// (docs/dieselairpath.md) and reports the injected fuel as w_inj_used: an excitation reaching below 1 mg at
// a 1 mg point is recorded as the clamped fuel, and a note says so; an excitation inside the plant's ranges is
// recorded exactly as commanded, without a note.
TEST(IdentifyFmu, RecordHoldsTheFuelThePlantInjected) {
  const UnitsInProcess in_process;
  GridConfig cfg = reduced();
  const auto sys = build_identification_system(cfg.system);
  OperatingPoint op = {};
  op.N_e_rpm = 1000;
  op.w_inj_mg = 1;
  std::tie(op.u_egr_pct, op.u_vgt_pct) = cfg.baseline.positions(op.N_e_rpm, op.w_inj_mg);
  ExcitationConfig ex = cfg.excitation;
  ex.fuel_min = 0;  // the excitation's low level 0.5 mg, below the plant's range
  const PointRecord rec = run_point(sys, cfg.system, op, ex);
  const auto n = static_cast<std::size_t>(rec.airpath.w.size());
  const ExcitationSignals commanded = excitation_for(op, ex, n);
  int clamped = 0;
  for (std::size_t k = 0; k < n; ++k) {
    ASSERT_EQ(rec.airpath.w(k), std::max(commanded.w_inj[k], 1.0)) << "sample " << k;
    clamped += commanded.w_inj[k] < 1.0;
  }
  EXPECT_GT(clamped, 0);
  ASSERT_EQ(rec.notes.size(), 1u);
  EXPECT_NE(rec.notes[0].find("injected other fuel than commanded in"), std::string::npos) << rec.notes[0];
  // The fuel gain of the holds is taken over the fuel injected (1.5 - 1 mg), not the commanded 1.5 - 0.5 mg:
  // the emissions holds' input difference says which.
  ASSERT_TRUE(rec.emissions.hold_dU.has_value());
  EXPECT_DOUBLE_EQ((*rec.emissions.hold_dU)(2, 2), 0.5);

  op.w_inj_mg = 60;
  std::tie(op.u_egr_pct, op.u_vgt_pct) = cfg.baseline.positions(op.N_e_rpm, op.w_inj_mg);
  const PointRecord inside = run_point(sys, cfg.system, op, cfg.excitation);
  const ExcitationSignals c2 = excitation_for(op, cfg.excitation, n);
  for (std::size_t k = 0; k < n; ++k) ASSERT_EQ(inside.airpath.w(k), c2.w_inj[k]) << "sample " << k;
  EXPECT_TRUE(inside.notes.empty()) << inside.notes.front();
}

// Tip-in holds (--tipin-holds): two more holds at the tip-in's airpath state, EGR closed and VGT open to its end stop.
// On DieselAirpath they lower chi_egr and p_im as a tip-in's deficit does, the emissions' EGR/VGT pairs are the
// baseline -> hold moves (flagged for the equalized gain solve), and the airpath's gains stay the small-move ones.
TEST(IdentifyFmu, TipInHoldsMoveTheAirpathToTheDeficit) {
  const UnitsInProcess in_process;
  GridConfig cfg = reduced();
  const auto sys = build_identification_system(cfg.system);
  OperatingPoint op = {};
  op.N_e_rpm = 1500;
  op.w_inj_mg = 120;
  std::tie(op.u_egr_pct, op.u_vgt_pct) = cfg.baseline.positions(op.N_e_rpm, op.w_inj_mg);
  ASSERT_GT(op.u_egr_pct, 5.0);
  ASSERT_LT(op.u_vgt_pct, 90.0);
  ExcitationConfig ex = cfg.excitation;
  const std::array<double, 3> base = {op.u_egr_pct, op.u_vgt_pct, op.w_inj_mg};
  const std::array<double, 6> lv = hold_levels(op, ex);
  for (int seg = 0; seg < 6; ++seg)
    for (int c = 0; c < 3; ++c)
      EXPECT_EQ(hold_inputs(op, ex, seg)[c], seg / 2 == c ? lv[seg] : base[c]) << seg << " " << c;
  EXPECT_EQ(hold_inputs(op, ex, 6), (std::array<double, 3>{ex.egr_min, base[1], base[2]}));
  EXPECT_EQ(hold_inputs(op, ex, 7), (std::array<double, 3>{base[0], ex.vgt_max, base[2]}));
  ExcitationConfig by = ex;  // --tipin-egr 4 --tipin-vgt 5: that far from the baseline, never beyond the range
  by.tipin_egr_pct = 4;
  by.tipin_vgt_pct = 5;
  EXPECT_EQ(hold_inputs(op, by, 6)[0], std::max(ex.egr_min, base[0] - 4));
  EXPECT_EQ(hold_inputs(op, by, 7)[1], std::min(ex.vgt_max, base[1] + 5));
  EXPECT_THROW(validate(by), std::invalid_argument);  // moves of holds that --tipin-holds does not add
  by.tipin_holds = true;
  EXPECT_NO_THROW(validate(by));
  by.tipin_vgt_pct = 0;
  EXPECT_THROW(validate(by), std::invalid_argument);

  const PointRecord small = run_point(sys, cfg.system, op, ex);
  ex.tipin_holds = true;
  const PointRecord tip = run_point(sys, cfg.system, op, ex);
  ASSERT_TRUE(tip.emissions.hold_dU.has_value());
  const Eigen::Matrix3d& dU = *tip.emissions.hold_dU;
  EXPECT_TRUE(tip.emissions.hold_moves_equalized);
  EXPECT_FALSE(small.emissions.hold_moves_equalized);
  EXPECT_LT(dU(1, 0), -5.0) << "EGR closed: chi_egr falls by more than 5 %-points\n" << dU;
  EXPECT_LT(dU(0, 1), -10.0) << "VGT open: p_im falls by more than 10 kPa\n" << dU;
  EXPECT_GT(dU.col(0).norm(), 3.0 * small.emissions.hold_dU->col(0).norm());
  // The baseline (end of the settling) is the low end of the tip-in pairs; the fuel pair is the small one.
  EXPECT_EQ(tip.emissions.hold_X_low->col(0), tip.emissions.x_ss);
  EXPECT_EQ(tip.emissions.hold_dU->col(2), small.emissions.hold_dU->col(2));
  ASSERT_TRUE(tip.airpath.G_ss && small.airpath.G_ss);
  EXPECT_EQ(*tip.airpath.G_ss, *small.airpath.G_ss);
  EXPECT_EQ(tip.airpath.z, small.airpath.z);  // the record before the holds is the same
}

// ... and an actuator the plant holds elsewhere than commanded (here DieselAirpath's EGR clamp at 100 %) is
// named by a note, where the fit alone would only flag the point ill-conditioned.
TEST(IdentifyFmu, ActuatorThePlantClampsIsNamed) {
  const UnitsInProcess in_process;
  GridConfig cfg = reduced();
  const auto sys = build_identification_system(cfg.system);
  OperatingPoint op = {};
  op.N_e_rpm = 1000;
  op.w_inj_mg = 60;
  std::tie(op.u_egr_pct, op.u_vgt_pct) = cfg.baseline.positions(op.N_e_rpm, op.w_inj_mg);
  op.u_egr_pct = 105;
  ExcitationConfig ex = cfg.excitation;
  ex.egr_max = 120;
  const PointRecord rec = run_point(sys, cfg.system, op, ex);
  bool named = false;
  for (const auto& n : rec.notes)
    named = named || n.find("effective EGR position settled at 100 % for the command 105 % (end of the settling)") !=
                         std::string::npos;
  EXPECT_TRUE(named) << (rec.notes.empty() ? std::string("no note") : rec.notes.front());
}

// Issue 14 item 3: the closed-loop validation gives the controller the calibration it validates on (its
// targets_file), not the one packed in the FMU. A calibration whose EGR-rate targets are 3 %-points lower
// everywhere: the controller must track those (within the tolerance of the test above), which the packed
// targets would miss by 3 %-points.
TEST(IdentifyFmu, ClosedLoopValidationUsesTheGivenCalibrationsTargets) {
  const UnitsInProcess in_process;
  namespace cal = dieselmpc::calibrate;
  const std::string path = shipped_table_path();
  if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " not shipped yet";
  const std::filesystem::path shipped = std::filesystem::path(DMPC_TEST_RESOURCES_DIR) / "calibration";
  const std::filesystem::path dir = std::filesystem::path(testing::TempDir()) / "identify_other_targets";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  for (const char* f : {cal::kFullLoadFile, cal::kTorqueFuelFile})
    std::filesystem::copy_file(shipped / f, dir / f);
  const cal::BaselineCalibration b = cal::BaselineCalibration::load(shipped / cal::kBaselineFile);
  std::vector<cal::BaselinePoint> points = b.points();
  for (auto& p : points) p.chi_egr_trg_pct = std::max(0.0, p.chi_egr_trg_pct - 3.0);
  cal::BaselineCalibration(b.N_e_axis_rpm(), b.w_inj_axis_mg(), points, b.header()).save(dir / cal::kBaselineFile);

  ValidationConfig vc = whtc_validation_config();
  vc.calibration_dir = dir.string();
  vc.duration_s = 10;
  // 30 s: from the look-up positions of the unshifted targets, 3 %-points of chi_egr at idle take the baseline
  // controller ~22 s on the table with the idle grid point (its idle airpath model is the measured one).
  vc.warmup_s = 30;
  vc.table_file = path;
  vc.controller.fmu = std::string(DMPC_TEST_FMU_DIR) + "/HierarchicalMPC.fmu";
  vc.controller.ssv = std::string(DMPC_TEST_RESOURCES_DIR) + "/hierarchicalmpc/baseline.ssv";
  const ValidationResult v = validate_on_whtc(hm::read_lpv_table_file(path), vc);
  const auto& t = v.trace;
  ASSERT_FALSE(t.chi.empty());
  EXPECT_NEAR(t.chi_trg.front(), b.chi_egr_trg_pct(t.N_e.front(), t.w_inj.front()) - 3.0, 1e-9);
  EXPECT_NEAR(t.chi.front(), t.chi_trg.front(), kClosedLoopTrackingTol_pct);
  EXPECT_NEAR(t.p_im.front(), t.p_im_trg.front(), kClosedLoopTrackingTol_kPa);
}

// Issue 14 items 2 and 4: `identify` writes into its --out folder, by default identify-out/ under the current
// directory, never into the source tree's resources/lpv unless asked; a table file name as --out (the old
// usage) is refused, as is --validate-only on a folder without a table.
TEST(IdentifyFmu, CommandWritesIntoItsOutFolderOnly) {
  const std::filesystem::path work = std::filesystem::path(testing::TempDir()) / "identify_out_default";
  std::filesystem::remove_all(work);
  std::filesystem::create_directories(work);
  const std::filesystem::path shipped = shipped_table_path();
  const auto shipped_time = std::filesystem::exists(shipped) ? std::filesystem::last_write_time(shipped)
                                                             : std::filesystem::file_time_type{};
  IdentifyOptions o;
  o.grid = reduced();
  o.grid.only = {{0, 0}};
  o.calibration_dir = std::string(DMPC_TEST_RESOURCES_DIR) + "/calibration";
  o.speeds = {1000, 1500};
  o.fuels = {60, 120};
  o.quiet = true;
  const std::filesystem::path before = std::filesystem::current_path();
  std::filesystem::current_path(work);
  int status = -1;
  EXPECT_NO_THROW(status = run(o));
  IdentifyOptions file_as_out = o;
  file_as_out.out = "tables/lpv_tables.txt";
  EXPECT_THROW(run(file_as_out), dieselmpc::UsageError);
  IdentifyOptions nothing_to_validate = o;
  nothing_to_validate.out = "empty";
  nothing_to_validate.validate_only = true;
  EXPECT_THROW(run(nothing_to_validate), dieselmpc::UsageError);
  std::filesystem::current_path(before);
  EXPECT_EQ(status, 0);
  EXPECT_TRUE(std::filesystem::is_regular_file(work / kDefaultOutDir / kTableFileName));
  EXPECT_FALSE(std::filesystem::exists(work / "tables"));
  if (std::filesystem::exists(shipped)) {
    EXPECT_EQ(std::filesystem::last_write_time(shipped), shipped_time);
  }
}

// A plant without lambda_O (docs/identify.md "Soot scheduled on λ"): identify with the soot λ term on (the default)
// says so and writes the format-2 table, byte for byte the file --no-soot-lambda writes for the same plant but for the
// report's line that says why; no FTP run. The foreign plant is DieselAirpath with lambda_O renamed to lambda,
// unpacked, edited and zipped as the retarget and calibrate tests make theirs; the emissions FMU's lambda_O input is
// connected to it (--connect), the identification's lambda_O role is not mapped (no --map).
TEST(IdentifyFmu, PlantWithoutLambdaOGetsTheFormat2Table) {
  namespace fs = std::filesystem;
  const dieselmpc::test_support::Scratch scratch("dmpc_identify_no_lambda_O");
  const fs::path src = scratch / "src", plant = scratch / "NoLambda.fmu";
  fs::copy(fs::path(DMPC_TEST_FMU_DIR) / "DieselAirpath", src, fs::copy_options::recursive);
  std::string xml = dieselmpc::test_support::read_text(src / "modelDescription.xml");
  const std::string key = "name=\"lambda_O\"";
  const auto at = xml.find(key);
  ASSERT_NE(at, std::string::npos);
  xml.replace(at, key.size(), "name=\"lambda\"");
  ASSERT_EQ(xml.find(key), std::string::npos);
  std::ofstream(src / "modelDescription.xml", std::ios::trunc) << xml;
  const std::string zip = "cd '" + src.string() + "' && zip -qr '" + plant.string() + "' .";
  ASSERT_EQ(std::system(zip.c_str()), 0);

  IdentifyOptions with;
  with.grid = reduced();
  with.grid.system.plant_fmu = plant;
  add_connection(with.grid.system, "lambda_O=lambda");  // EmissionsPhysics reads λ: fed, but not mapped to the role
  with.calibration_dir = std::string(DMPC_TEST_RESOURCES_DIR) + "/calibration";
  with.speeds = {1000, 1500};
  with.fuels = {60, 120};
  with.quiet = true;
  with.command_line = "test_identify no lambda_O";
  ASSERT_TRUE(with.soot_lambda);  // the default
  with.out = (scratch / "with").string();
  IdentifyOptions without = with;
  without.soot_lambda = false;
  without.out = (scratch / "without").string();
  testing::internal::CaptureStderr();
  const int status_with = run(with);
  const std::string err = testing::internal::GetCapturedStderr();
  ASSERT_EQ(status_with, 0) << err;
  ASSERT_EQ(run(without), 0);
  EXPECT_NE(err.find("NOTE identify: none: the plant has no lambda_O output (map it with --map lambda_O=<name>); the table "
                     "stays format 2"),
            std::string::npos)
      << err;

  const std::string a = dieselmpc::test_support::read_text(fs::path(with.out) / kTableFileName);
  const std::string b = dieselmpc::test_support::read_text(fs::path(without.out) / kTableFileName);
  ASSERT_EQ(b.rfind("dieselmpc-lpv 2\n", 0), 0u) << b.substr(0, 40);
  const std::string note = "# soot lambda term: none: the plant has no lambda_O output (map it with --map lambda_O=<name>)\n";
  const auto note_at = a.find(note);
  ASSERT_NE(note_at, std::string::npos) << a;
  EXPECT_EQ(std::string(a).erase(note_at, note.size()), b);  // byte for byte, the note apart
  for (const char* format3 : {"lambda_ss", "soot_lambda_curve", "nox_egr_curve"}) {
    EXPECT_EQ(a.find(format3), std::string::npos) << format3;
  }
  const hm::LpvTable t = hm::read_lpv_table_file((fs::path(with.out) / kTableFileName).string());
  EXPECT_FALSE(t.emissions_at(1200, 90).has_lambda_term());
  EXPECT_EQ(t.soot_lambda, nullptr);
  EXPECT_EQ(t.nox_egr, nullptr);
}
