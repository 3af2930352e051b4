// The calibration against the plant itself: optimiser results re-checked with the plant library directly
// (not through the calibration's own evaluation), local optimality, plausibility and consistency of the
// shipped tables, determinism, and the command on a reduced grid reproducing the shipped full-load entries.
#include <gtest/gtest.h>
#include "dieselmpc/test_paths.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <unistd.h>

#include "dieselmpc/test_support/command.hpp"
#include "dieselmpc/test_support/scratch.hpp"
#include "dieselmpc/calibrate/calibration.hpp"
#include "dieselmpc/dieselairpath/steady_state.hpp"

namespace fs = std::filesystem;
using namespace dieselmpc;
using namespace dieselmpc::calibrate;

namespace {

const std::string kRes = DMPC_TEST_RESOURCES_DIR;
const fs::path kShipped = fs::path(kRes) / "calibration";

const Engine& engine() {
  static const Engine e = Engine::load(kRes + "/dieselairpath/engine_parameters.txt",
                                       kRes + "/dieselairpath/fuel_system_maps.csv");
  return e;
}

airpath::Signals plant(double n, double w, double egr, double vgt) {
  return airpath::solve_steady_state(engine().plant, airpath::Inputs{n, w, egr, vgt}).signals;
}

double chi_pct(const airpath::Signals& s) { return 100.0 * s.W_egr / (s.W_egr + s.W_c); }

// The shipped limits, read back from the shipped file's header (so the tests follow a re-run with others).
struct Shipped {
  FullLoadCurve curve = FullLoadCurve::load(kShipped / kFullLoadFile);
  TorqueFuelMap map = TorqueFuelMap::load(kShipped / kTorqueFuelFile);
  BaselineCalibration baseline = BaselineCalibration::load(kShipped / kBaselineFile);
  double lambda_min = std::stod(curve.header().get("lambda_min (full load)"));
  double p_em_max = std::stod(curve.header().get("p_em_max_kPa"));
  double n_t_max = std::stod(curve.header().get("n_t_max_rpm"));
  double w_max = std::stod(curve.header().get("w_inj_max_mg"));
};
const Shipped& shipped() {
  static const Shipped s;
  return s;
}

int run_cli(std::vector<std::string> args) {
  args.insert(args.begin(), "calibrate");
  return test_support::run_dieselmpc(std::move(args));
}

}  // namespace

TEST(CalibrationFullLoad, OptimumMeetsEveryLimitAndIsLocallyOptimal) {
  FullLoadSettings s;
  s.speeds_rpm = {600, 1000, 1500, 1900};
  const FullLoadResult r = compute_full_load(engine(), s, RunSettings{});
  ASSERT_EQ(r.points.size(), 4u);
  for (const auto& p : r.points) {
    SCOPED_TRACE("N_e = " + std::to_string(p.N_e_rpm));
    const airpath::Signals x = plant(p.N_e_rpm, p.w_inj_mg, p.u_egr_pct, p.u_vgt_pct);
    EXPECT_GE(x.lambda_O, s.lambda_min - 1e-9);
    EXPECT_LE(x.p_em_Pa * 1e-3, s.p_em_max_kPa + 1e-9);
    EXPECT_LE(x.n_t_rpm, s.n_t_max_rpm + 1e-6);
    EXPECT_LE(p.w_inj_mg, s.w_inj_max_mg);
    EXPECT_NEAR(x.M_e_Nm, p.M_max_Nm, 1e-6);
    // Torque rises with fuel, so at the optimum some limit must be active.
    EXPECT_NE(p.active_limits & (kLimitSmoke | kLimitPem | kLimitTurbo | kLimitFuel), 0u);
    // No neighbouring VGT position (with its own largest admissible fuel) gives more torque.
    for (double dv : {-3.0, 3.0}) {
      const double vgt = std::clamp(p.u_vgt_pct + dv, s.u_vgt_min_pct, s.u_vgt_max_pct);
      if (vgt == p.u_vgt_pct) continue;
      double lo = 10, hi = s.w_inj_max_mg;
      auto ok = [&](double w) {
        const auto y = plant(p.N_e_rpm, w, p.u_egr_pct, vgt);
        return y.lambda_O >= s.lambda_min && y.p_em_Pa * 1e-3 <= s.p_em_max_kPa && y.n_t_rpm <= s.n_t_max_rpm;
      };
      if (ok(hi)) lo = hi;
      for (int k = 0; k < 40 && hi - lo > 1e-4; ++k) (ok(0.5 * (lo + hi)) ? lo : hi) = 0.5 * (lo + hi);
      EXPECT_LE(plant(p.N_e_rpm, lo, p.u_egr_pct, vgt).M_e_Nm, p.M_max_Nm + 0.5) << "VGT " << vgt;
    }
  }
  // The low speed is smoke-limited, the high speed limited by the exhaust side (p_em or turbo speed).
  EXPECT_TRUE(r.points[0].active_limits & kLimitSmoke);
  EXPECT_TRUE(r.points[3].active_limits & (kLimitPem | kLimitTurbo));
}

TEST(CalibrationFullLoad, ShippedCurveIsPlausible) {
  const auto& c = shipped().curve;
  ASSERT_GE(c.points().size(), 10u);
  EXPECT_EQ(c.header().command.rfind("dieselmpc calibrate", 0), 0u);
  EXPECT_FALSE(c.header().version.empty());
  // torque rises to a peak and falls after it; the peak is inside the range
  const auto& p = c.points();
  const std::size_t ipk = std::max_element(p.begin(), p.end(), [](auto& a, auto& b) { return a.M_max_Nm < b.M_max_Nm; }) - p.begin();
  ASSERT_GT(ipk, 0u);
  ASSERT_LT(ipk, p.size() - 1);
  for (std::size_t i = 1; i <= ipk; ++i) EXPECT_GT(p[i].M_max_Nm, p[i - 1].M_max_Nm - 0.5) << p[i].N_e_rpm;
  for (std::size_t i = ipk + 1; i < p.size(); ++i) EXPECT_LT(p[i].M_max_Nm, p[i - 1].M_max_Nm + 0.5) << p[i].N_e_rpm;
  EXPECT_GT(c.M_peak_Nm() - p.front().M_max_Nm, 200);
  EXPECT_GT(c.M_peak_Nm() - p.back().M_max_Nm, 200);
  // maximum power strictly inside the speed range, in the band of a 13 L HD engine
  EXPECT_GT(c.N_e_Pmax_rpm(), c.N_e_min_rpm() + 100);
  EXPECT_LT(c.N_e_Pmax_rpm(), c.N_e_max_rpm() - 100);
  EXPECT_GT(c.P_max_kW(), 250);
  EXPECT_LT(c.P_max_kW(), 500);
  // motoring torque negative, more negative with speed (friction and pumping grow with it)
  for (std::size_t i = 0; i < p.size(); ++i) {
    EXPECT_LT(p[i].M_motoring_Nm, 0);
    if (i > 0) {
      EXPECT_LT(p[i].M_motoring_Nm, p[i - 1].M_motoring_Nm);
    }
  }
  // every shipped point within the limits, checked with the plant
  for (std::size_t i = 0; i < p.size(); i += 5) {
    const auto x = plant(p[i].N_e_rpm, p[i].w_inj_mg, p[i].u_egr_pct, p[i].u_vgt_pct);
    EXPECT_GE(x.lambda_O, shipped().lambda_min - 1e-9);
    EXPECT_LE(x.p_em_Pa * 1e-3, shipped().p_em_max + 1e-9);
    EXPECT_LE(x.n_t_rpm, shipped().n_t_max + 1e-6);
    EXPECT_NEAR(x.M_e_Nm, p[i].M_max_Nm, 1e-5);
  }
}

TEST(CalibrationBaseline, ConstraintsTargetsAndEgrShape) {
  BaselineSettings s;
  s.speeds_rpm = {900, 1500};
  s.fuels_mg = {25, 75, 125, 250};
  const auto& sh = shipped();
  RunSettings one;
  one.threads = 1;
  const BaselineResult r = compute_baseline(engine(), s, sh.curve, sh.lambda_min, sh.p_em_max, sh.n_t_max, one);
  EXPECT_EQ(r.infeasible, 0);
  for (std::size_t k = 0; k < r.points.size(); ++k) {
    const double n = s.speeds_rpm[k / 4], w = s.fuels_mg[k % 4];
    const auto& q = r.points[k];
    SCOPED_TRACE(std::to_string(n) + " rpm, " + std::to_string(w) + " mg");
    EXPECT_EQ(q.full_load, w >= sh.curve.fuel_max_mg(n) ? 1 : 0);
    const double w_run = q.full_load ? sh.curve.fuel_max_mg(n) : w;
    const auto x = plant(n, w_run, q.u_egr_pct, q.u_vgt_pct);
    // the targets are the plant's steady state at the calibrated positions
    EXPECT_NEAR(x.p_im_Pa * 1e-3, q.p_im_trg_kPa, 1e-6 * q.p_im_trg_kPa);
    EXPECT_NEAR(chi_pct(x), q.chi_egr_trg_pct, 1e-6);
    EXPECT_LE(x.p_em_Pa * 1e-3, sh.p_em_max * (1 + kFeasibilityTolerance));
    EXPECT_LE(x.n_t_rpm, sh.n_t_max * (1 + kFeasibilityTolerance));
    if (!q.full_load) {
      const double lam_bound = sh.lambda_min + s.lambda_margin_full_load +
                               (s.lambda_margin_part_load - s.lambda_margin_full_load) * (1 - w / sh.curve.fuel_max_mg(n));
      EXPECT_GE(x.lambda_O, lam_bound * (1 - kFeasibilityTolerance));
      EXPECT_LE(q.u_egr_pct, s.u_egr_max_pct + 1e-9);
    }
  }
  // EGR rate at part load above the full-load EGR rate at each speed
  for (std::size_t i = 0; i < 2; ++i) {
    const double part = std::max(r.points[i * 4 + 0].chi_egr_trg_pct, r.points[i * 4 + 1].chi_egr_trg_pct);
    EXPECT_GT(part, r.points[i * 4 + 3].chi_egr_trg_pct + 5.0);
    EXPECT_GT(part, 10.0);  // a production-like EGR rate
  }
  // the thread count does not change the result (red-black smoothing)
  RunSettings two;
  two.threads = 2;
  const BaselineResult r2 = compute_baseline(engine(), s, sh.curve, sh.lambda_min, sh.p_em_max, sh.n_t_max, two);
  for (std::size_t k = 0; k < r.points.size(); ++k) {
    EXPECT_EQ(r.points[k].u_egr_pct, r2.points[k].u_egr_pct);
    EXPECT_EQ(r.points[k].u_vgt_pct, r2.points[k].u_vgt_pct);
  }
}

TEST(CalibrationBaseline, ShippedTableShape) {
  const auto& b = shipped().baseline;
  EXPECT_EQ(b.N_e_axis_rpm().size(), 9u);
  EXPECT_EQ(b.w_inj_axis_mg().size(), 11u);
  EXPECT_EQ(b.header().get("infeasible points"), "0");
  for (std::size_t i = 0; i < b.N_e_axis_rpm().size(); ++i) {
    const double n = b.N_e_axis_rpm()[i];
    const double w_fl = shipped().curve.fuel_max_mg(n);
    double part = 0, high = 0;
    int np = 0, nh = 0;
    for (std::size_t j = 0; j < b.w_inj_axis_mg().size(); ++j) {
      const double r = b.w_inj_axis_mg()[j] / w_fl;
      const auto& q = b.at(i, j);
      EXPECT_EQ(q.full_load, r >= 1 ? 1 : 0);
      if (r > 0.05 && r < 0.6) part += q.chi_egr_trg_pct, ++np;
      if (r >= 1) high += q.chi_egr_trg_pct, ++nh;
      EXPECT_GE(q.lambda_O, shipped().lambda_min - 1e-6);
    }
    ASSERT_GT(np, 0);
    ASSERT_GT(nh, 0);
    EXPECT_GT(part / np, high / nh + 5.0) << n << " rpm";  // EGR rate higher at part load than at full load
  }
}

TEST(CalibrationTorqueMap, InverseAgainstThePlant) {
  const auto& sh = shipped();
  for (double n : {650.0, 1000.0, 1375.0, 1800.0})
    for (double frac : {0.1, 0.35, 0.6, 0.9}) {
      const double m = frac * sh.curve.M_max_Nm(n);
      const double w = sh.map.fuel_for_torque_mg(n, m);
      SCOPED_TRACE(std::to_string(n) + " rpm, " + std::to_string(m) + " N.m");
      EXPECT_GT(w, 0);
      EXPECT_LE(w, sh.curve.fuel_max_mg(n));
      EXPECT_NEAR(sh.map.torque_Nm(n, w), m, 1e-6);
      // the plant at that fuel with the baseline positions delivers the torque (interpolation error only)
      const auto x = plant(n, w, sh.baseline.u_egr_pct(n, w), sh.baseline.u_vgt_pct(n, w));
      EXPECT_NEAR(x.M_e_Nm, m, 0.01 * sh.curve.M_peak_Nm());
    }
  // full-load torque demand gives the full-load fuel; the map there is close to the curve
  for (const auto& p : sh.curve.points()) {
    EXPECT_NEAR(sh.map.fuel_for_torque_mg(p.N_e_rpm, p.M_max_Nm * 1.01), p.w_inj_mg, 1e-9);
    EXPECT_NEAR(sh.map.torque_Nm(p.N_e_rpm, p.w_inj_mg), p.M_max_Nm, 0.005 * p.M_max_Nm) << p.N_e_rpm;
    EXPECT_NEAR(sh.map.torque_Nm(p.N_e_rpm, 0), p.M_motoring_Nm, 1e-9);
  }
}

TEST(CalibrationCommand, ReducedGridReproducesShippedFullLoadEntries) {
  const test_support::Scratch scratch("dmpc_calib_reduced");
  const fs::path out = scratch / "out";
  ASSERT_EQ(run_cli({"--quiet", "--out", out.string(), "--curve-speeds", "700,1200,1850", "--grid-speeds", "700,1850",
                     "--grid-fuels", "25,150,250", "--map-fuels", "0,10,100,250"}),
            0);
  const FullLoadCurve c = FullLoadCurve::load(out / kFullLoadFile);
  const TorqueFuelMap m = TorqueFuelMap::load(out / kTorqueFuelFile);
  const BaselineCalibration b = BaselineCalibration::load(out / kBaselineFile);
  EXPECT_EQ(b.points().size(), 6u);
  EXPECT_EQ(m.grid().y().size(), 4u);
  EXPECT_NE(c.header().command.find("--curve-speeds 700,1200,1850"), std::string::npos);
  for (const auto& p : c.points()) {
    const auto it = std::find_if(shipped().curve.points().begin(), shipped().curve.points().end(),
                                 [&](const FullLoadPoint& q) { return q.N_e_rpm == p.N_e_rpm; });
    ASSERT_NE(it, shipped().curve.points().end());
    // each speed is optimised on its own, so the entries are those of the shipped file (to its 10 digits)
    EXPECT_NEAR(p.M_max_Nm, it->M_max_Nm, 1e-6 * it->M_max_Nm) << p.N_e_rpm;
    EXPECT_NEAR(p.w_inj_mg, it->w_inj_mg, 1e-6 * it->w_inj_mg);
    EXPECT_NEAR(p.u_vgt_pct, it->u_vgt_pct, 1e-6 * 100);
    EXPECT_NEAR(p.u_egr_pct, it->u_egr_pct, 1e-6 * 100);
    EXPECT_EQ(p.active_limits, it->active_limits);
  }
}

TEST(CalibrationCommand, DefaultRunReproducesTheShippedFiles) {
  // The shipped tables are what the default command writes (the header's command line aside).
  const test_support::Scratch scratch("dmpc_calib_full");
  const fs::path out = scratch / "out";
  ASSERT_EQ(run_cli({"--quiet", "--out", out.string()}), 0);
  const auto a = FullLoadCurve::load(out / kFullLoadFile);
  const auto& b = shipped().curve;
  ASSERT_EQ(a.points().size(), b.points().size());
  for (std::size_t i = 0; i < a.points().size(); ++i) {
    EXPECT_NEAR(a.points()[i].M_max_Nm, b.points()[i].M_max_Nm, 1e-6 * b.points()[i].M_max_Nm);
    EXPECT_NEAR(a.points()[i].M_motoring_Nm, b.points()[i].M_motoring_Nm, 1e-6 * std::abs(b.points()[i].M_motoring_Nm));
    EXPECT_EQ(a.points()[i].active_limits, b.points()[i].active_limits);
  }
  const auto m = TorqueFuelMap::load(out / kTorqueFuelFile);
  ASSERT_EQ(m.grid().values().size(), shipped().map.grid().values().size());
  for (std::size_t k = 0; k < m.grid().values().size(); ++k)
    EXPECT_NEAR(m.grid().values()[k], shipped().map.grid().values()[k], 1e-6 * (1 + std::abs(m.grid().values()[k])));
  const auto bl = BaselineCalibration::load(out / kBaselineFile);
  ASSERT_EQ(bl.points().size(), shipped().baseline.points().size());
  for (std::size_t k = 0; k < bl.points().size(); ++k) {
    const auto &p = bl.points()[k], &q = shipped().baseline.points()[k];
    EXPECT_NEAR(p.u_egr_pct, q.u_egr_pct, 1e-6);
    EXPECT_NEAR(p.u_vgt_pct, q.u_vgt_pct, 1e-6);
    EXPECT_NEAR(p.p_im_trg_kPa, q.p_im_trg_kPa, 1e-6 * q.p_im_trg_kPa);
    EXPECT_NEAR(p.chi_egr_trg_pct, q.chi_egr_trg_pct, 1e-6);
  }
}

TEST(CalibrationCommand, UsageAndInputErrors) {
  testing::internal::CaptureStdout();
  EXPECT_EQ(run_cli({"--help"}), 0);
  EXPECT_NE(testing::internal::GetCapturedStdout().find("usage: dieselmpc calibrate"), std::string::npos);
  testing::internal::CaptureStderr();
  EXPECT_EQ(run_cli({"--bogus"}), 2);
  EXPECT_EQ(run_cli({"--grid-fuels", "10,5"}), 2);
  EXPECT_EQ(run_cli({"--curve-speeds", "400:100:900"}), 2);
  EXPECT_EQ(run_cli({"--map-fuels", "1,10,250"}), 2);
  EXPECT_EQ(run_cli({"--lambda-min", "abc"}), 2);
  testing::internal::GetCapturedStderr();
  // a malformed parameter file: exit 1 and the message names file and line
  const test_support::Scratch scratch("dmpc_calib_badparam");
  const fs::path& dir = scratch.path();
  const fs::path bad = dir / "params.txt";
  std::ofstream(bad) << "c_pa        abc            J/(kg.K)\n";
  testing::internal::CaptureStderr();
  EXPECT_EQ(run_cli({"--quiet", "--parameters", bad.string(), "--out", (dir / "out").string()}), 1);
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find(bad.string() + ":1"), std::string::npos) << err;
}

TEST(CalibrationPoint, ErrorNamesTheOperatingPoint) {
  try {
    evaluate_point(engine(), 1200, NAN, 10, 50);
    FAIL() << "no error";
  } catch (const CalibrationError& e) {
    EXPECT_NE(std::string(e.what()).find("N_e = 1200 rpm"), std::string::npos) << e.what();
  }
}

TEST(CalibrationFullLoad, InfeasibleLimitsGiveAnErrorNamingTheSpeed) {
  FullLoadSettings s;
  s.speeds_rpm = {1000, 1200};
  s.lambda_min = 500;  // no fuel >= 10 mg reaches it
  s.start_vgt_pct = {50};
  s.max_evaluations = 100;
  RunSettings one;
  one.threads = 1;
  try {
    compute_full_load(engine(), s, one);
    FAIL() << "no error";
  } catch (const CalibrationError& e) {
    EXPECT_NE(std::string(e.what()).find("N_e = 1000 rpm"), std::string::npos) << e.what();
  }
}
