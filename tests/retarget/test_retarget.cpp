// `dieselmpc retarget` (docs/retarget.md): the rules on the shipped files, then the shortened end-to-end run on
// the built DieselAirpath.fmu (--coarse --keep-nn) against the shipped calibration and tunings, the study on the
// folder it wrote with no edits, and the errors.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "dieselmpc/test_support/command.hpp"
#include "dieselmpc/test_support/scratch.hpp"
#include "dieselmpc/cycles/scenario.hpp"
#include "dieselmpc/calibration/tables.hpp"
#include "dieselmpc/test_paths.hpp"
#include "dieselmpc/retarget/retarget.hpp"
#include "dieselmpc/retarget/tunings.hpp"
#include "dieselmpc/hierarchicalmpc/airpath_parameters.hpp"

namespace fs = std::filesystem;
using namespace dieselmpc;

namespace {

const fs::path kRes = DMPC_TEST_RESOURCES_DIR;
const fs::path kFmus = DMPC_TEST_FMU_DIR;

int run_cli(std::vector<std::string> args) { return dieselmpc::test_support::run_dieselmpc(std::move(args)); }

std::string read(const fs::path& f) {
  std::ifstream in(f);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

double soot_max_of(const fs::path& ssv) {
  const std::string s = read(ssv), key = "name=\"soot_max\"><ssv:Real value=\"";
  const auto at = s.find(key);
  EXPECT_NE(at, std::string::npos) << ssv;
  return std::stod(s.substr(at + key.size()));
}

}  // namespace

TEST(RetargetRules, StepRampOnTheShippedCalibrationIsTheShippedCase) {
  const test_support::Scratch scratch("dmpc_retarget_sr");
  const fs::path& dir = scratch.path();
  std::ofstream(dir / "step_ramp.csv") << retarget::retarget_step_ramp(fs::path(DMPC_TEST_CYCLES_DIR) / "step_ramp.csv",
                                                                      kRes / "calibration", kRes / "calibration");
  const auto a = cycles::load_step_ramp(dir / "step_ramp.csv");
  const auto b = cycles::load_step_ramp(fs::path(DMPC_TEST_CYCLES_DIR) / "step_ramp.csv");
  EXPECT_EQ(a.t_s, b.t_s);
  EXPECT_EQ(a.N_e_rpm, b.N_e_rpm);
  EXPECT_EQ(a.w_inj_mg, b.w_inj_mg);
}

TEST(RetargetRules, SootRatioOfTheShippedTableIsOne) {
  const fs::path t = kRes / "lpv" / "lpv_tables.txt";
  EXPECT_NEAR(retarget::soot_level_ratio(t, t), 1.0, 1e-12);
}

// The airpath weights retarget writes (tunings.hpp): on the shipped table (identified on DieselAirpath, the
// engine the defaults were tuned on) the rule keeps the defaults, and the tunings carry them exactly, so a
// retargeted DieselAirpath runs the controller our study runs. With two samples of unmodelled delay the rule
// slows the feedback (x4, the figure of docs/hierarchicalmpc.md) and the tunings carry that.
TEST(RetargetRules, AirpathWeightsOnTheShippedTableAreTheDefaultsWrittenExactly) {
  const fs::path t = kRes / "lpv" / "lpv_tables.txt";
  const retarget::AirpathChoice c = retarget::choose_airpath(t);
  EXPECT_TRUE(c.result.satisfied) << c.summary();
  EXPECT_EQ(c.result.scale, 1.0) << c.summary();
  const auto defaults = hierarchicalmpc::airpath_parameter_values(hierarchicalmpc::AirpathMpcParameters{});
  EXPECT_EQ(c.values, defaults);
  EXPECT_GT(c.judged_points, c.result.points.size() / 2);
  const fs::path shipped = kRes / "hierarchicalmpc" / "empc_b.ssv";
  const std::string ssv = retarget::tuning_ssv(shipped, 1.0, c.values, "test");
  ASSERT_EQ(defaults.size(), 16u);
  for (const auto& [name, value] : defaults) {
    const std::string key = "name=\"" + name + "\"><ssv:Real value=\"";
    const auto at = ssv.find(key);
    ASSERT_NE(at, std::string::npos) << name;
    EXPECT_EQ(std::stod(ssv.substr(at + key.size())), value) << name;  // bit for bit
    EXPECT_EQ(ssv.find(key, at + 1), std::string::npos) << name << " written twice";
  }
  std::printf("%s\n", c.summary().c_str());

  hierarchicalmpc::AirpathTuningRule delayed;
  delayed.delay_samples = 2;
  const retarget::AirpathChoice d = retarget::choose_airpath(t, delayed);
  EXPECT_EQ(d.result.scale, 4.0) << d.summary();
  const std::string slower = retarget::tuning_ssv(shipped, 1.0, d.values, "test");
  EXPECT_NE(slower.find("name=\"R_fb_u_egr\"><ssv:Real value=\"0.0040000000000000001\""), std::string::npos);
  EXPECT_NE(slower.find("name=\"R_fb_output_chi_egr\"><ssv:Real value=\"40\""), std::string::npos);
  // A tuning that sets an airpath parameter itself has it replaced, not doubled.
  const test_support::Scratch scratch("dmpc_retarget_airpath");
  const fs::path& dir = scratch.path();
  std::string own = read(shipped);
  own.replace(own.find("  </ssv:Parameters>"), 0, "    <ssv:Parameter name=\"R_fb_u_vgt\"><ssv:Real value=\"7\"/></ssv:Parameter>\n");
  std::ofstream(dir / "own.ssv") << own;
  const std::string replaced = retarget::tuning_ssv(dir / "own.ssv", 1.0, d.values, "test");
  EXPECT_EQ(replaced.find("value=\"7\""), std::string::npos);
  const auto first = replaced.find("name=\"R_fb_u_vgt\"");
  EXPECT_NE(first, std::string::npos);
  EXPECT_EQ(replaced.find("name=\"R_fb_u_vgt\"", first + 1), std::string::npos);
}

TEST(Retarget, CoarseKeepNnOnDieselAirpathReproducesTheShippedCalibrationAndRunsTheStudy) {
  const test_support::Scratch scratch("dmpc_retarget_e2e");
  const fs::path dir = scratch / "out";
  ASSERT_EQ(run_cli({"retarget", "--plant", (kFmus / "DieselAirpath.fmu").string(), "--out", dir.string(), "--keep-nn",
                     "--coarse", "--quiet", "--plant-param", "smoke_limiter=false"}),
            0);
  for (const char* f : {"plant/DieselAirpath.fmu", "calibration/full_load_curve.csv", "calibration/torque_fuel_map.csv",
                        "calibration/baseline_calibration.csv", "lpv/lpv_tables.txt", "tunings/baseline.ssv", "tunings/empc_d.ssv",
                        "cycles/step_ramp.csv", "closed_loop.ssd", "retarget.md"})
    EXPECT_TRUE(fs::exists(dir / f)) << f;
  EXPECT_FALSE(fs::exists(dir / "dyno"));  // --keep-nn

  // The calibration through FMI against the shipped (library) one, at the coarse speeds (all on the shipped
  // 50 rpm curve): the full-load torque within 0.5 % (the smoke limiter of the FMU is on, the library has
  // none; the optimum is the same within COBYLA's and the steady-state solver's accuracy).
  const auto shipped = calibrate::FullLoadCurve::load(kRes / "calibration" / calibrate::kFullLoadFile);
  const auto curve = calibrate::FullLoadCurve::load(dir / "calibration" / calibrate::kFullLoadFile);
  ASSERT_EQ(curve.points().size(), 11u);
  for (const auto& p : curve.points()) {
    EXPECT_NEAR(p.M_max_Nm, shipped.M_max_Nm(p.N_e_rpm), 5e-3 * shipped.M_max_Nm(p.N_e_rpm)) << p.N_e_rpm;
    EXPECT_NEAR(p.M_motoring_Nm, shipped.motoring_torque_Nm(p.N_e_rpm), 0.02 * std::abs(shipped.motoring_torque_Nm(p.N_e_rpm)))
        << p.N_e_rpm;
  }
  EXPECT_NEAR(curve.P_max_kW(), shipped.P_max_kW(), 5e-3 * shipped.P_max_kW());
  // The baseline on the coarse grid against the library's calibration of the same grid (the shipped 9 x 11
  // table is another problem: the smoothing couples grid neighbours). Where the objective is flat in the
  // positions (low speed and load: little EGR authority) the two COBYLA paths end at different positions, so
  // the intake-pressure target and the full-load flags are compared (docs/retarget.md, "Measured"). The FMU's
  // smoke limiter is off here, as the library has none: on, it cuts the fuel where COBYLA explores low lambda and
  // steers it elsewhere (500-875 rpm, 167 mg: VGT 79 against 20 %).
  const auto bl1 = calibrate::BaselineCalibration::load(dir / "calibration" / calibrate::kBaselineFile);
  ASSERT_EQ(bl1.points().size(), 36u);  // 5 speeds and the idle speed x 4 fuels and two light loads
  auto list = [](const std::vector<double>& v) {
    std::string out;
    char b[40];
    for (double x : v) {
      std::snprintf(b, sizeof b, "%.17g", x);
      if (!out.empty()) out += ',';
      out += b;
    }
    return out;
  };
  std::vector<double> curve_speeds;
  for (const auto& p : curve.points()) curve_speeds.push_back(p.N_e_rpm);
  const fs::path lib = dir / "library_calibration";
  ASSERT_EQ(run_cli({"calibrate", "--quiet", "--out", lib.string(), "--curve-speeds", list(curve_speeds), "--grid-speeds",
                     list(bl1.N_e_axis_rpm()), "--grid-fuels", list(bl1.w_inj_axis_mg())}),
            0);
  const auto bl0 = calibrate::BaselineCalibration::load(lib / calibrate::kBaselineFile);
  ASSERT_EQ(bl0.points().size(), bl1.points().size());
  for (std::size_t k = 0; k < bl0.points().size(); ++k) {
    const auto &p = bl0.points()[k], &q = bl1.points()[k];
    EXPECT_NEAR(q.p_im_trg_kPa, p.p_im_trg_kPa, 0.03 * p.p_im_trg_kPa) << k;
    EXPECT_EQ(q.full_load, p.full_load) << k;
    std::printf("baseline point %zu: u_egr %.2f / %.2f, u_vgt %.2f / %.2f, p_im %.2f / %.2f kPa, chi_egr %.2f / %.2f %% (FMI / library)\n", k,
                q.u_egr_pct, p.u_egr_pct, q.u_vgt_pct, p.u_vgt_pct, q.p_im_trg_kPa, p.p_im_trg_kPa, q.chi_egr_trg_pct, p.chi_egr_trg_pct);
  }

  // Tunings: the shipped five, soot_max engine-relative: on the same engine near 1 (the coarse grid samples the
  // soot map coarsely: 1.20 with the limiter off, 1.08 on).
  for (const char* t : {"baseline", "empc_a", "empc_b", "empc_c", "empc_d"}) {
    const double s0 = soot_max_of(kRes / "hierarchicalmpc" / (std::string(t) + ".ssv"));
    EXPECT_NEAR(soot_max_of(dir / "tunings" / (std::string(t) + ".ssv")), s0, 0.25 * s0) << t;  // 1.20 measured (coarse grid)
    EXPECT_NE(read(dir / "tunings" / (std::string(t) + ".ssv")).find("file:../lpv/lpv_tables.txt"), std::string::npos);
    EXPECT_NE(read(dir / "tunings" / (std::string(t) + ".ssv")).find("name=\"R_fb_output_p_im\""), std::string::npos);
  }
  std::printf("%s\n", read(dir / "retarget.md").c_str());
  // The same engine (same GUID): the physics second opinion stays; the plant is DIR's copy.
  const std::string ssd = read(dir / "closed_loop.ssd");
  EXPECT_NE(ssd.find("source=\"plant/DieselAirpath.fmu\""), std::string::npos);
  EXPECT_NE(ssd.find("name=\"physics\""), std::string::npos);
  EXPECT_NE(ssd.find("source=\"tunings/baseline.ssv\""), std::string::npos);

  // The study on the folder, unedited (shortened: the step/ramp case, two tunings).
  ASSERT_EQ(run_cli({"paper", "--system", (dir / "closed_loop.ssd").string(), "--tuning-dir", (dir / "tunings").string(),
                     "--calibration", (dir / "calibration").string(), "--step-ramp", (dir / "cycles" / "step_ramp.csv").string(),
                     "--fmu-dir", kFmus.string(), "--scenarios", "step_ramp", "--tunings", "baseline,empc_b", "--duration", "20",
                     "--no-figures", "--quiet", "--jobs", "2", "--out", (dir / "study").string()}),
            0);
  EXPECT_TRUE(fs::exists(dir / "study" / "report.md"));
}

TEST(Retarget, ErrorsNameWhatIsWrong) {
  const test_support::Scratch scratch("dmpc_retarget_errors");
  const fs::path& dir = scratch.path();
  // A plant FMU without a variable the pipeline needs: exit 1, the calibrate step named with the variable.
  const fs::path broken = dir / "src";
  fs::copy(kFmus / "DieselAirpath", broken, fs::copy_options::recursive);
  std::string xml = read(broken / "modelDescription.xml");
  const auto at = xml.find("name=\"lambda_O\"");
  ASSERT_NE(at, std::string::npos);
  xml.replace(at, std::string("name=\"lambda_O\"").size(), "name=\"lambda\"");
  std::ofstream(broken / "modelDescription.xml", std::ios::trunc) << xml;
  const std::string zip = "cd '" + broken.string() + "' && zip -qr '" + (dir / "Vendor.fmu").string() + "' .";
  ASSERT_EQ(std::system(zip.c_str()), 0);
  testing::internal::CaptureStderr();
  testing::internal::CaptureStdout();
  EXPECT_EQ(run_cli({"retarget", "--plant", (dir / "Vendor.fmu").string(), "--out", (dir / "out").string(), "--keep-nn", "--quiet"}), 1);
  testing::internal::GetCapturedStdout();
  std::string err = testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("no variable 'lambda_O' (output, 1)"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(dir / "out" / "closed_loop.ssd"));
  // Usage: no plant, the source tree as the output.
  testing::internal::CaptureStderr();
  EXPECT_EQ(run_cli({"retarget", "--out", (dir / "x").string()}), 2);
  EXPECT_EQ(run_cli({"retarget", "--plant", (kFmus / "DieselAirpath.fmu").string(), "--out", kRes.parent_path().string()}), 2);
  err = testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("source tree"), std::string::npos) << err;
  // The engine limits reach the calibrate step, whose checks refuse a smoke limit at or below stoichiometric.
  testing::internal::CaptureStderr();
  EXPECT_EQ(run_cli({"retarget", "--plant", (kFmus / "DieselAirpath.fmu").string(), "--out", (dir / "limits").string(),
                     "--keep-nn", "--quiet", "--lambda-min", "0.9"}),
            2);
  err = testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("--lambda-min must be above 1"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(dir / "limits" / "calibration" / "full_load_curve.csv"));
}
