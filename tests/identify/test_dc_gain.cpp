// The identified airpath models' steady-state gains against a second implementation of the same quantity:
// the DieselAirpath library's own steady-state solver (solve_steady_state, pseudo-transient Newton on the
// balance equations, no co-simulation, no FMU, no fit). At grid points of the shipped table:
//     G_model = (I − A)⁻¹ [B  B_f]      (d p_im, d chi_egr per d u_egr, d u_vgt, d w_inj)
//     G_plant = central differences of the plant's steady state at the table's v_ss, w_ss, with the
//               identification's excitation amplitudes (3 %-points, max(3 %, 0.5 mg)), i.e. the same secant.
// The numbers are in docs/identify.md.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>

#include "dieselmpc/airpath/parameters.hpp"
#include "dieselmpc/airpath/steady_state.hpp"
#include "dieselmpc/lpv/lpv_file.hpp"

namespace ap = dieselmpc::airpath;
namespace hm = dieselmpc::hierarchicalmpc;

namespace {
// Relative to the row's largest plant gain (see below). The table's gains come from settled holds in the
// co-simulation (FMU, CVODE at its tolerances, 20 s holds); the solver's from Newton to 1e-11: they agree to
// well under 1 %. The plain one-step LS of the earlier tables missed d p_im / d u_egr by 75-92 % and the fuel
// gains by 15-30 % (docs/identify.md), which this bound rejects.
constexpr double kDcGainTolerance = 0.05;

Eigen::Vector2d steady_z(const ap::Parameters& P, double N, double w, double egr, double vgt) {
  const ap::Signals s = ap::solve_steady_state(P, ap::Inputs{N, w, egr, vgt}).signals;
  return {1e-3 * s.p_im_Pa, 100.0 * s.W_egr / (s.W_egr + s.W_c)};  // the FMU's p_im [kPa], chi_egr [%]
}
}  // namespace

TEST(IdentifyDcGain, AirpathGainsMatchThePlantSteadyState) {
  const std::string path = std::string(IDENTIFY_TEST_RESOURCES_DIR) + "/lpv/lpv_tables.txt";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " not shipped yet";
  const hm::LpvTable table = hm::read_lpv_table_file(path);
  const ap::Parameters P = ap::load_parameters(std::string(IDENTIFY_TEST_RESOURCES_DIR) + "/dieselairpath/engine_parameters.txt");
  // Grid points (speed, fuel index) over the part-load area the WHTC and the FTP spend their time in, with EGR
  // open (at the full-load points the valve is closed and p_im > p_em: no EGR gain to compare).
  const std::vector<std::pair<int, int>> points = {{2, 2}, {3, 4}, {4, 3}, {4, 5}, {5, 6}, {6, 4}, {7, 6}};
  std::printf("  i j  N_e   w  | plant dp/degr dp/dvgt dchi/degr dchi/dvgt dp/dw dchi/dw | model (same order)\n");
  for (auto [i, j] : points) {
    const auto& pt = table.point(i, j);
    const auto& m = pt.airpath;
    const double N = table.speeds_rpm()[i], w = table.fuels_mg()[j];
    const double egr = m.v_ss(0), vgt = m.v_ss(1);
    const double de = 3.0, dv = 3.0, dw = std::max(0.03 * w, 0.5);
    Eigen::Matrix<double, 2, 3> Gp;
    Gp.col(0) = (steady_z(P, N, w, egr + de, vgt) - steady_z(P, N, w, egr - de, vgt)) / (2 * de);
    Gp.col(1) = (steady_z(P, N, w, egr, vgt + dv) - steady_z(P, N, w, egr, vgt - dv)) / (2 * dv);
    Gp.col(2) = (steady_z(P, N, w + dw, egr, vgt) - steady_z(P, N, w - dw, egr, vgt)) / (2 * dw);
    Eigen::Matrix<double, 2, 3> BB;
    BB << m.B, m.B_f;
    const Eigen::Matrix<double, 2, 3> Gm = (Eigen::Matrix2d::Identity() - m.A).inverse() * BB;
    std::printf("  %d %d %5.0f %4.0f | %8.3f %8.3f %8.3f %8.3f %8.3f %8.3f | %8.3f %8.3f %8.3f %8.3f %8.3f %8.3f\n", i,
                j, N, w, Gp(0, 0), Gp(0, 1), Gp(1, 0), Gp(1, 1), Gp(0, 2), Gp(1, 2), Gm(0, 0), Gm(0, 1), Gm(1, 0),
                Gm(1, 1), Gm(0, 2), Gm(1, 2));
    // The steady state the table starts from is the plant's (settled co-simulation vs the solver).
    const Eigen::Vector2d z0 = steady_z(P, N, w, egr, vgt);
    EXPECT_NEAR(m.z_ss(0), z0(0), 2e-3 * z0(0)) << "p_im_ss at (" << i << ", " << j << ")";
    EXPECT_NEAR(m.z_ss(1), z0(1), 0.05) << "chi_egr_ss at (" << i << ", " << j << ")";
    // Each output's gain row against the plant's, relative to the row's largest plant gain, so that a coupling
    // term that is small for the plant has to be small for the model too.
    for (int r = 0; r < 2; ++r) {
      const double scale = Gp.row(r).head<2>().cwiseAbs().maxCoeff();
      for (int c = 0; c < 2; ++c)
        EXPECT_NEAR(Gm(r, c), Gp(r, c), kDcGainTolerance * scale)
            << "gain (" << r << ", " << c << ") at grid point (" << i << ", " << j << ")";
      EXPECT_NEAR(Gm(r, 2), Gp(r, 2), kDcGainTolerance * std::abs(Gp(r, 2)) + 1e-3)
          << "fuel gain of output " << r << " at grid point (" << i << ", " << j << ")";
    }
  }
}
