#include "plant_lpv.hpp"

#include <cmath>

#include "dieselmpc/calibration/tables.hpp"
#include "dieselmpc/airpath/parameters.hpp"
#include "dieselmpc/airpath/steady_state.hpp"
#include "synthetic_lpv.hpp"

namespace dieselmpc::hierarchicalmpc::test {
namespace {
Eigen::Vector2d steady_z(const airpath::Parameters& P, double N, double w, double egr, double vgt) {
  const airpath::Signals s = airpath::solve_steady_state(P, airpath::Inputs{N, w, egr, vgt}).signals;
  return {1e-3 * s.p_im_Pa, 100.0 * s.W_egr / (s.W_egr + s.W_c)};
}
}  // namespace

LpvTable plant_linearised_table(const std::vector<double>& speeds, const std::vector<double>& fuels,
                                const std::string& calibration_csv) {
  const airpath::Parameters P = airpath::load_parameters(DIESELMPC_AIRPATH_RESOURCE_DIR "/engine_parameters.txt");
  const calibrate::BaselineCalibration cal = calibrate::BaselineCalibration::load(calibration_csv);
  const LpvTable synthetic = synthetic_table();
  LpvTable t(speeds, fuels);
  t.command = "plant_linearised_table() (tests/hierarchicalmpc): DieselAirpath steady-state finite differences";
  t.sample_time_emissions_s = 0.1;
  t.sample_time_airpath_s = 0.05;
  // Assumed closed-valve time constants of the airpath response (0.3 s p_im, 0.15 s EGR rate) at Ts = 0.05 s.
  const Eigen::Matrix2d A = Eigen::Vector2d(std::exp(-0.05 / 0.3), std::exp(-0.05 / 0.15)).asDiagonal();
  for (int i = 0; i < t.num_speeds(); ++i)
    for (int j = 0; j < t.num_fuels(); ++j) {
      const double N = speeds[i], w = fuels[j];
      const double egr = cal.u_egr_pct(N, w), vgt = cal.u_vgt_pct(N, w);
      const double d = 1.0;  // % and mg: central differences
      Eigen::Matrix2d G;
      G.col(0) = (steady_z(P, N, w, egr + d, vgt) - steady_z(P, N, w, egr - d, vgt)) / (2 * d);
      G.col(1) = (steady_z(P, N, w, egr, vgt + d) - steady_z(P, N, w, egr, vgt - d)) / (2 * d);
      const Eigen::Vector2d Gw = (steady_z(P, N, w + d, egr, vgt) - steady_z(P, N, w - d, egr, vgt)) / (2 * d);
      LpvPoint& p = t.point(i, j);
      p.airpath.A = A;
      p.airpath.B = (Eigen::Matrix2d::Identity() - A) * G;
      p.airpath.B_f = (Eigen::Matrix2d::Identity() - A) * Gw;
      p.airpath.z_ss = steady_z(P, N, w, egr, vgt);
      p.airpath.v_ss << egr, vgt;
      p.emissions = synthetic.emissions_at(N, w);
    }
  t.update_spectral_radii();
  return t;
}

}  // namespace dieselmpc::hierarchicalmpc::test
