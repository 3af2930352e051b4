// With the shipped calibration tables (`dieselmpc calibrate`), the steady-state design sits inside their
// full-load curve, reaches idle and motoring, and moves the actuators around their baseline.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "dieselmpc/calibration/tables.hpp"
#include "dyno/design.hpp"
#include "dyno/envelope.hpp"

using namespace dieselmpc::dyno;
namespace cal = dieselmpc::calibrate;

TEST(DynoCalibration, DesignFollowsTheShippedFullLoadCurveAndBaseline) {
  const std::filesystem::path dir = DYNO_TEST_CALIBRATION_DIR;
  if (!std::filesystem::exists(dir / cal::kBaselineFile)) GTEST_SKIP() << "no calibration tables in " << dir;
  ASSERT_TRUE(have_calibration_library());
  const Envelope env = calibration_envelope(dir);
  const auto full = cal::FullLoadCurve::load(dir / cal::kFullLoadFile);
  const auto base = cal::BaselineCalibration::load(dir / cal::kBaselineFile);
  const auto tq = cal::TorqueFuelMap::load(dir / cal::kTorqueFuelFile);
  const auto pts = steady_state_design(env, SteadyDesignOptions{});
  ASSERT_EQ(pts.size(), 306u);
  for (const auto& p : pts) {
    SCOPED_TRACE(p.label());
    EXPECT_LE(p.cmd.w_inj_mg, full.fuel_max_mg(p.cmd.N_e_rpm) + 1e-9);
    // Fuelled sites: at least 5 % of full-load torque (at the baseline positions); idle: zero torque;
    // motoring: the plant's minimum fuel, negative torque.
    const double M_Nm = tq.torque_Nm(p.cmd.N_e_rpm, p.cmd.w_inj_mg), M_max_Nm = full.M_max_Nm(p.cmd.N_e_rpm);
    if (p.load_fraction >= 0) {
      EXPECT_GT(M_Nm, 0.04 * M_max_Nm);
    }
    if (p.site == 1) {
      EXPECT_NEAR(M_Nm, 0, 0.01 * M_max_Nm);
    }
    if (p.load_fraction == -1) {
      EXPECT_LT(M_Nm, 0);
    }
    if (p.move == 0) {
      EXPECT_NEAR(p.cmd.u_egr_pct, base.u_egr_pct(p.cmd.N_e_rpm, p.cmd.w_inj_mg), 1e-9);
      EXPECT_NEAR(p.cmd.u_vgt_pct, base.u_vgt_pct(p.cmd.N_e_rpm, p.cmd.w_inj_mg), 1e-9);
    }
  }
  EXPECT_NE(env.source.find("calibration tables"), std::string::npos);
  EXPECT_THROW(calibration_envelope(dir / "missing"), std::runtime_error);
}
