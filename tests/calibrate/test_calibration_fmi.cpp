// `calibrate --plant X.fmu`: the same optimisations through FMI (master/import) on the built DieselAirpath.fmu,
// against the library-based calibration of the same grid (the second implementation: the C++ plant library and
// its steady-state solver); the errors for a plant FMU the calibration cannot use.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <vector>

#include "dieselmpc/calibrate/command.hpp"
#include "dieselmpc/calibrate/fmi_plant.hpp"
#include "dieselmpc/test_support/command.hpp"
#include "dieselmpc/test_support/scratch.hpp"
#include "dieselmpc/calibration/tables.hpp"
#include "dieselmpc/test_paths.hpp"
#include "dieselmpc/import/fmu.hpp"

namespace fs = std::filesystem;
using namespace dieselmpc;
using namespace dieselmpc::calibrate;

namespace {

const fs::path kPlantFmu = fs::path(DMPC_TEST_FMU_DIR) / "DieselAirpath.fmu";
const fs::path kPlantExtracted = fs::path(DMPC_TEST_FMU_DIR) / "DieselAirpath";

int run_cli(std::vector<std::string> args) {
  args.insert(args.begin(), "calibrate");
  return test_support::run_dieselmpc(std::move(args));
}

// The FMU unpacked into the new folder d (in a scratch folder) with its modelDescription.xml edited by `edit`.
fs::path edited_copy(const fs::path& d, const std::function<void(std::string&)>& edit) {
  fs::copy(kPlantExtracted, d, fs::copy_options::recursive);
  std::ifstream in(d / "modelDescription.xml");
  std::stringstream ss;
  ss << in.rdbuf();
  std::string xml = ss.str();
  edit(xml);
  std::ofstream(d / "modelDescription.xml", std::ios::trunc) << xml;
  return d;
}

void rename_variable(std::string& xml, const std::string& from, const std::string& to) {
  const std::string key = "name=\"" + from + "\"";
  const auto at = xml.find(key);
  ASSERT_NE(at, std::string::npos) << from;
  xml.replace(at, key.size(), "name=\"" + to + "\"");
}

// The reduced grid both calibrations run (each full-load speed is optimised on its own, the baseline's
// smoothing couples the 2 x 3 points only among themselves).
const std::vector<std::string> kGrid{"--curve-speeds", "700,1200,1850", "--grid-speeds", "700,1850",
                                     "--grid-fuels", "25,150,250", "--map-fuels", "0,10,100,250"};

}  // namespace

TEST(CalibrationFmi, DieselAirpathFmuMatchesTheLibraryCalibration) {
  ASSERT_TRUE(fs::exists(kPlantFmu)) << kPlantFmu;
  const test_support::Scratch scratch("dmpc_calib_fmi");
  const fs::path lib = scratch / "lib", fmi = scratch / "fmi";
  std::vector<std::string> a{"--quiet", "--out", lib.string()}, b{"--quiet", "--out", fmi.string(), "--plant", kPlantFmu.string(),
                                                                   "--plant-param", "smoke_limiter=false"};
  a.insert(a.end(), kGrid.begin(), kGrid.end());
  b.insert(b.end(), kGrid.begin(), kGrid.end());
  ASSERT_EQ(run_cli(a), 0);
  ASSERT_EQ(run_cli(b), 0);
  const FullLoadCurve c1 = FullLoadCurve::load(lib / kFullLoadFile), c2 = FullLoadCurve::load(fmi / kFullLoadFile);
  ASSERT_EQ(c1.points().size(), c2.points().size());
  EXPECT_NE(c2.header().get("plant FMU").find("DieselAirpath.fmu"), std::string::npos);
  EXPECT_NE(c2.header().get("speed range").find("500..2000 rpm (declared"), std::string::npos);
  EXPECT_NE(c2.header().get("steady state").find("starts at the steady state"), std::string::npos) << c2.header().get("steady state");
  EXPECT_EQ(c2.header().get("cylinders").substr(0, 2), "6 ");
  for (std::size_t i = 0; i < c1.points().size(); ++i) {
    const auto &p = c1.points()[i], &q = c2.points()[i];
    // The FMU initialises at the steady state with the same solver (from its generic guess, not warm-started):
    // the optimum agrees to the solver's accuracy.
    EXPECT_NEAR(q.M_max_Nm, p.M_max_Nm, 1e-4 * p.M_max_Nm) << p.N_e_rpm;
    EXPECT_NEAR(q.w_inj_mg, p.w_inj_mg, 1e-3 * p.w_inj_mg) << p.N_e_rpm;
    EXPECT_EQ(q.active_limits, p.active_limits) << p.N_e_rpm;
    // Motoring torque: extrapolated from 1 and 2 mg through FMI, the pumping + friction work in the library.
    EXPECT_NEAR(q.M_motoring_Nm, p.M_motoring_Nm, 0.01 * std::abs(p.M_motoring_Nm)) << p.N_e_rpm;
  }
  const BaselineCalibration b1 = BaselineCalibration::load(lib / kBaselineFile), b2 = BaselineCalibration::load(fmi / kBaselineFile);
  ASSERT_EQ(b1.points().size(), b2.points().size());
  for (std::size_t k = 0; k < b1.points().size(); ++k) {
    const auto &p = b1.points()[k], &q = b2.points()[k];
    EXPECT_NEAR(q.u_egr_pct, p.u_egr_pct, 0.5) << k;
    EXPECT_NEAR(q.u_vgt_pct, p.u_vgt_pct, 0.5) << k;
    EXPECT_NEAR(q.p_im_trg_kPa, p.p_im_trg_kPa, 5e-3 * p.p_im_trg_kPa) << k;
    EXPECT_NEAR(q.chi_egr_trg_pct, p.chi_egr_trg_pct, 0.3) << k;
    EXPECT_EQ(q.full_load, p.full_load) << k;
  }
  const TorqueFuelMap m1 = TorqueFuelMap::load(lib / kTorqueFuelFile), m2 = TorqueFuelMap::load(fmi / kTorqueFuelFile);
  ASSERT_EQ(m1.grid().values().size(), m2.grid().values().size());
  for (std::size_t k = 0; k < m1.grid().values().size(); ++k)
    EXPECT_NEAR(m2.grid().values()[k], m1.grid().values()[k], 0.01 * std::abs(m1.grid().values()[k]) + 1.0) << k;
}

TEST(CalibrationFmi, GridsFollowThePlantsDeclaredRanges) {
  // DieselAirpath's ranges give the shipped grids exactly; another range keeps their relative positions.
  const test_support::Scratch scratch("dmpc_calib_fmi_ranges");
  const fs::path d = edited_copy(scratch / "fmu", [](std::string& xml) {
    const auto n = xml.find("name=\"N_e\"");
    const auto a = xml.find("min=\"500\" max=\"2000\"", n);
    ASSERT_NE(a, std::string::npos);
    xml.replace(a, std::string("min=\"500\" max=\"2000\"").size(), "min=\"600\" max=\"1800\"");
    const auto w = xml.find("name=\"w_inj\"");
    const auto b = xml.find("min=\"1\" max=\"250\"", w);
    ASSERT_NE(b, std::string::npos);
    xml.replace(b, std::string("min=\"1\" max=\"250\"").size(), "min=\"1\" max=\"150\"");
  });
  FmiPlant shipped(master::Fmu::load_extracted(kPlantExtracted)), other(master::Fmu::load_extracted(d));
  CalibrateOptions o1, o2, reference;
  adapt_to_plant(o1, shipped);
  adapt_to_plant(o2, other);
  EXPECT_EQ(o1.curve_speeds_rpm, reference.curve_speeds_rpm);
  EXPECT_EQ(o1.baseline.speeds_rpm, reference.baseline.speeds_rpm);
  EXPECT_EQ(o1.baseline.fuels_mg, reference.baseline.fuels_mg);
  EXPECT_EQ(o1.map_fuels_mg, reference.map_fuels_mg);
  EXPECT_EQ(o1.full_load.w_inj_max_mg, 250.0);
  EXPECT_EQ(o2.curve_speeds_rpm.front(), 600.0);
  EXPECT_EQ(o2.curve_speeds_rpm.back(), 1800.0);
  EXPECT_EQ(o2.curve_speeds_rpm.size(), 25u);  // 600:50:1800
  EXPECT_EQ(o2.baseline.speeds_rpm, (std::vector<double>{600, 760, 920, 1080, 1240, 1400, 1560, 1680, 1800}));
  EXPECT_EQ(o2.baseline.fuels_mg, (std::vector<double>{1, 15, 30, 45, 60, 75, 90, 105, 120, 135, 150}));
  EXPECT_EQ(o2.map_fuels_mg.back(), 150.0);
  EXPECT_EQ(o2.full_load.w_inj_max_mg, 150.0);
}

TEST(CalibrationFmi, MissingOrMisdeclaredVariablesAreOneErrorNamingEach) {
  const test_support::Scratch scratch("dmpc_calib_fmi_missing");
  const fs::path d = edited_copy(scratch / "fmu", [](std::string& xml) {
    rename_variable(xml, "n_t", "turbo_speed");
    rename_variable(xml, "X_Oe", "X_O_exhaust");
    const auto at = xml.find("unit=\"kPa\"", xml.find("name=\"p_em\""));
    xml.replace(at, std::string("unit=\"kPa\"").size(), "unit=\"bar\"");
  });
  try {
    FmiPlant p(master::Fmu::load_extracted(d));
    FAIL() << "no error";
  } catch (const CalibrationError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("no variable 'n_t' (output, rpm)"), std::string::npos) << m;
    EXPECT_NE(m.find("no variable 'X_Oe'"), std::string::npos) << m;
    EXPECT_NE(m.find("'p_em' declares unit 'bar', the interface's is 'kPa'"), std::string::npos) << m;
    EXPECT_NE(m.find("cannot be calibrated"), std::string::npos) << m;
  }
  // The command: exit 1 with the same message, nothing written.
  const fs::path out = scratch / "out", packed = scratch / "packed";
  fs::create_directories(packed);
  const std::string zip = "cd '" + d.string() + "' && zip -qr '" + (packed / "Broken.fmu").string() + "' .";
  ASSERT_EQ(std::system(zip.c_str()), 0);
  testing::internal::CaptureStderr();
  EXPECT_EQ(run_cli({"--quiet", "--out", out.string(), "--plant", (packed / "Broken.fmu").string()}), 1);
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("no variable 'n_t'"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(out / kFullLoadFile));
}

TEST(CalibrationFmi, UnknownPlantParameterIsAnError) {
  try {
    FmiPlantOptions o;
    o.parameters = {{"no_such_parameter", "1"}};
    FmiPlant p(master::Fmu::load_extracted(kPlantExtracted), o);
    FAIL() << "no error";
  } catch (const CalibrationError& e) {
    EXPECT_NE(std::string(e.what()).find("no_such_parameter=1: no such variable"), std::string::npos) << e.what();
  }
}

TEST(CalibrationFmi, PlantsOwnSmokeLimiterCapsTheFullLoadAtTheInjectedFuel) {
  // DieselAirpath.fmu with an ECU smoke-limiter map of its own that holds lambda >= 1.5 up to 1000 rpm, above
  // the calibration's full-load limit 1.3: the plant cuts every steady full-load request there (as the vendor
  // plant's first limiter map did at 500 rpm), and injects what it is asked above 1100 rpm (lambda_min 1.2).
  const test_support::Scratch scratch("dmpc_calib_fmi_limiter");
  const fs::path& d = scratch.path();
  const fs::path map = d / "smoke_limiter_strict.csv";
  std::ofstream(map) << "# lambda_min above the full-load limit at low speed\nN_e_rpm,lambda_min\n500,1.5\n1000,1.5\n1100,1.2\n2000,1.2\n";
  const fs::path fmi = d / "fmi", lib = d / "lib";
  std::vector<std::string> b{"--quiet", "--out", fmi.string(), "--plant", kPlantFmu.string(), "--plant-param",
                             "smoke_limiter_file=" + map.string()};
  b.insert(b.end(), kGrid.begin(), kGrid.end());
  ASSERT_EQ(run_cli(b), 0);
  const FullLoadCurve c = FullLoadCurve::load(fmi / kFullLoadFile);
  const TorqueFuelMap m = TorqueFuelMap::load(fmi / kTorqueFuelFile);  // loads: the torque rises up to the full-load fuel
  ASSERT_EQ(c.points().size(), 3u);
  const std::string cap = c.header().get("plant fuel cap");
  EXPECT_NE(cap.find("at 1 of 3 full-load speeds the plant injected less than requested"), std::string::npos) << cap;
  EXPECT_NE(cap.find("700 rpm: requested 250, injected"), std::string::npos) << cap;
  EXPECT_NE(c.header().get("injected fuel").find("the plant's w_inj_used"), std::string::npos);  // not the W_f fallback

  // The second implementation: the library's full-load optimisation at lambda_O >= 1.5 (700 rpm: the limiter's
  // lambda, which the ECU estimates exactly at steady state) and at the calibration's 1.3 (1200, 1850 rpm).
  const Engine engine = Engine::load((fs::path(DMPC_TEST_RESOURCES_DIR) / "dieselairpath/engine_parameters.txt").string(),
                                     (fs::path(DMPC_TEST_RESOURCES_DIR) / "dieselairpath/fuel_system_maps.csv").string());
  FullLoadSettings strict, shipped;
  strict.speeds_rpm = {700, 750};
  strict.lambda_min = 1.5;
  shipped.speeds_rpm = {1200, 1850};
  const FullLoadResult r15 = compute_full_load(engine, strict, RunSettings{}), r13 = compute_full_load(engine, shipped, RunSettings{});
  const FullLoadPoint& limited = c.points()[0];
  EXPECT_EQ(limited.N_e_rpm, 700.0);
  EXPECT_TRUE(limited.active_limits & kLimitPlant) << limits_to_string(limited.active_limits);
  EXPECT_FALSE(limited.active_limits & (kLimitSmoke | kLimitFuel)) << limits_to_string(limited.active_limits);
  EXPECT_NEAR(limited.lambda_O, 1.5, 2e-3);
  EXPECT_NEAR(limited.w_inj_mg, r15.points[0].w_inj_mg, 5e-3 * r15.points[0].w_inj_mg);
  EXPECT_NEAR(limited.M_max_Nm, r15.points[0].M_max_Nm, 5e-3 * r15.points[0].M_max_Nm);
  EXPECT_EQ(m.fuel_max_mg(700), limited.w_inj_mg);
  for (std::size_t i = 1; i < 3; ++i) {
    const auto &p = r13.points[i - 1], &q = c.points()[i];
    EXPECT_EQ(q.active_limits & kLimitPlant, 0u) << q.N_e_rpm;
    EXPECT_NEAR(q.M_max_Nm, p.M_max_Nm, 1e-4 * p.M_max_Nm) << q.N_e_rpm;
    EXPECT_NEAR(q.w_inj_mg, p.w_inj_mg, 1e-3 * p.w_inj_mg) << q.N_e_rpm;
  }

  // The plant delivers what the tables say: the full-load fuel and every part-load baseline point are injected as
  // requested, and the full-load torque is the plant's at that fuel.
  FmiPlantOptions po;
  po.parameters = {{"smoke_limiter_file", map.string()}};
  FmiPlant plant(master::Fmu::load(kPlantFmu), po);
  const PointResult at_full = plant.evaluate(700, limited.w_inj_mg, limited.u_egr_pct, limited.u_vgt_pct, std::nullopt);
  EXPECT_NEAR(at_full.w_inj_applied_mg, limited.w_inj_mg, 1e-4 * limited.w_inj_mg);
  EXPECT_NEAR(at_full.M_e_Nm, limited.M_max_Nm, 1e-3 * limited.M_max_Nm);
  const BaselineCalibration bl = BaselineCalibration::load(fmi / kBaselineFile);
  int part_load = 0;
  for (std::size_t i = 0; i < bl.N_e_axis_rpm().size(); ++i)
    for (std::size_t j = 0; j < bl.w_inj_axis_mg().size(); ++j) {
      const BaselinePoint& q = bl.at(i, j);
      if (q.full_load) continue;
      ++part_load;
      const double n = bl.N_e_axis_rpm()[i], w = bl.w_inj_axis_mg()[j];
      const PointResult r = plant.evaluate(n, w, q.u_egr_pct, q.u_vgt_pct, std::nullopt);
      EXPECT_GE(r.w_inj_applied_mg, w * (1 - 2e-4)) << n << " rpm " << w << " mg";
    }
  EXPECT_GE(part_load, 2);
}

TEST(CalibrationFmi, VendorPlantsSmokeLimiterCutsTheFullLoadBelowItsLambda) {
  // The vendor-style plant (tests/vendor_plant, a different structure) with its own boost-compensated smoke
  // limiter, lambda_min 1.20 at 500 rpm on the ECU's fresh-air estimate. A full-load limit below it (lambda_O >=
  // 1.15) leaves the limiter to cut the steady full load at low speed: the curve is at what the plant injects.
  const fs::path vendor = DMPC_TEST_VENDOR_FMU;
  ASSERT_TRUE(fs::exists(vendor)) << vendor;
  const test_support::Scratch scratch("dmpc_calib_fmi_vendor_limiter");
  const fs::path d = scratch / "out";
  ASSERT_EQ(run_cli({"--quiet", "--out", d.string(), "--plant", vendor.string(), "--lambda-min", "1.15", "--curve-speeds",
                     "500,1000,2500", "--grid-speeds", "500,2500", "--grid-fuels", "15,75,150", "--map-fuels", "0,6,60,150"}),
            0);
  const FullLoadCurve c = FullLoadCurve::load(d / kFullLoadFile);
  const TorqueFuelMap m = TorqueFuelMap::load(d / kTorqueFuelFile);  // the torque rises up to the full-load fuel
  const FullLoadPoint& low = c.points()[0];
  ASSERT_EQ(low.N_e_rpm, 500.0);
  EXPECT_TRUE(low.active_limits & kLimitPlant) << limits_to_string(low.active_limits);
  EXPECT_GT(low.lambda_O, 1.15 * 1.002);  // the plant's limiter, not the calibration's limit, ended the fuel
  EXPECT_NE(c.header().get("plant fuel cap").find("500 rpm: requested"), std::string::npos) << c.header().get("plant fuel cap");
  EXPECT_EQ(m.fuel_max_mg(500), low.w_inj_mg);

  // The plant at the written point: a request of the full 150 mg is cut to the curve's fuel; with the limiter
  // off, the curve's fuel at the same positions gives the curve's torque (the limiter is the only cut).
  FmiPlant on(master::Fmu::load(vendor));
  const PointResult cut = on.evaluate(500, 150, low.u_egr_pct, low.u_vgt_pct, std::nullopt);
  EXPECT_NEAR(cut.w_inj_applied_mg, low.w_inj_mg, 1e-3 * low.w_inj_mg);
  FmiPlantOptions po;
  po.parameters = {{"smoke_limiter", "false"}};
  FmiPlant off(master::Fmu::load(vendor), po);
  const PointResult free = off.evaluate(500, low.w_inj_mg, low.u_egr_pct, low.u_vgt_pct, std::nullopt);
  EXPECT_NEAR(free.M_e_Nm, low.M_max_Nm, 1e-3 * low.M_max_Nm);
  // Without its limiter 5 % more fuel gives more torque there: the cap, not the engine, ends the curve.
  const PointResult more = off.evaluate(500, 1.05 * low.w_inj_mg, low.u_egr_pct, low.u_vgt_pct, std::nullopt);
  EXPECT_GT(more.M_e_Nm, low.M_max_Nm * 1.01);
}
