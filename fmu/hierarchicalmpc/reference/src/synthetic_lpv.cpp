#include "dieselmpc/hierarchicalmpc/reference/synthetic_lpv.hpp"

#include <cmath>
#include <vector>

namespace dieselmpc::hierarchicalmpc::reference {

double synthetic_p_im_kPa(double N_e, double w) { return 100.0 + 1.2 * w + 0.03 * (N_e - 800.0); }
double synthetic_chi_egr_pct(double N_e, double w) { return 35.0 - 0.15 * w - 0.004 * (N_e - 800.0); }

LpvTable synthetic_table() {
  std::vector<double> speeds, fuels;
  for (int i = 0; i < 9; ++i) speeds.push_back(800.0 + 200.0 * i);  // 800 … 2400 rpm
  for (int j = 0; j < 11; ++j) fuels.push_back(10.0 + 12.0 * j);    // 10 … 130 mg/stroke
  LpvTable t(speeds, fuels);
  t.command = "synthetic_table() (fmu/hierarchicalmpc/reference)";
  t.sample_time_emissions_s = 0.1;
  t.sample_time_airpath_s = 0.05;
  for (int i = 0; i < 9; ++i)
    for (int j = 0; j < 11; ++j) {
      const double s = double(i) / 8.0, f = double(j) / 10.0;  // 0 … 1 across the grid
      LpvPoint& p = t.point(i, j);
      // Emissions: NOx rises with p_im and fuel and falls with EGR; soot the opposite for p_im and EGR.
      EmissionsLpvModel& e = p.emissions;
      e.A << 0.55 + 0.1 * s, 0.03, -0.02, 0.6 + 0.1 * f;
      Eigen::Matrix<double, 2, 3> K;  // normalised steady-state gain
      K << 0.5 + 0.2 * f, -0.9 - 0.2 * s, 0.6, -0.6, 0.5 + 0.2 * f, 0.7 + 0.1 * s;
      e.B = (Eigen::Matrix2d::Identity() - e.A) * K;
      const double p_ss = synthetic_p_im_kPa(speeds[i], fuels[j]), chi_ss = synthetic_chi_egr_pct(speeds[i], fuels[j]);
      e.x_ss << 400.0 + 8.0 * fuels[j] + 0.1 * (speeds[i] - 800.0), 1.0 + 0.03 * fuels[j];
      e.sigma_x << 150.0 + 50.0 * f, 0.8 + 0.4 * f;
      e.u_ss << p_ss, chi_ss, fuels[j];
      e.sigma_u << 15.0 + 5 * s, 4.0, 5.0 + 2.0 * f;
      p.fit.emissions_rms << 0.05, 0.07;
      // Airpath (Ts 0.05 s): opening EGR raises chi and lowers p_im; opening the VGT lowers both.
      AirpathLpvModel& a = p.airpath;
      a.A << 0.86 - 0.04 * s, 0.02, 0.03, 0.78 - 0.03 * s;
      Eigen::Matrix2d G;  // steady-state gain, kPa/% and %/%
      G << -0.3 - 0.1 * f, -1.5 - 0.5 * s, 0.45, -0.25;
      a.B = (Eigen::Matrix2d::Identity() - a.A) * G;
      a.B_f = (Eigen::Matrix2d::Identity() - a.A) * Eigen::Vector2d(1.2, -0.15);
      a.z_ss << p_ss, chi_ss;
      a.v_ss << 30.0 + 10.0 * s, 50.0 - 10.0 * f;
      p.fit.airpath_rms << 0.8, 0.3;
    }
  t.update_spectral_radii();
  return t;
}

}  // namespace dieselmpc::hierarchicalmpc::reference

namespace dieselmpc::hierarchicalmpc::reference {

void EmissionsPlant::step(double N_e, const Eigen::Vector3d& u) {
  const EmissionsLpvModel m = table->emissions_at(N_e, u[2]);
  const Eigen::Vector2d xt = (x - m.x_ss).cwiseQuotient(m.sigma_x);
  const Eigen::Vector3d ut = (u - m.u_ss).cwiseQuotient(m.sigma_u);
  const Eigen::Vector2d xn = m.A * xt + gain * (m.B * ut);
  x = m.x_ss + m.sigma_x.cwiseProduct(xn) + offset;
}

void EmissionsPlant::settle(double N_e, const Eigen::Vector3d& u, int steps) {
  for (int k = 0; k < steps; ++k) step(N_e, u);
}

void AirpathPlant::step(double N_e, double w_inj, const Eigen::Vector2d& v) {
  const AirpathLpvModel m = table->airpath_at(N_e, w_inj);
  z = m.z_ss + m.A * (z - m.z_ss) + m.B * gain * (v - m.v_ss) + m.B_f * (w_inj - m.w_inj_ss_mg) + offset;
}

}  // namespace dieselmpc::hierarchicalmpc::reference
