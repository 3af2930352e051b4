// Diagnostic, not a benchmark: the airpath LPV model's DC gains against the DieselAirpath plant's true
// steady-state gains at the baseline calibration's actuator positions, and the eigenvalues of
// G_plant·G_model⁻¹. A rate-based integrator converges along each eigenvector at a speed proportional to
// its eigenvalue: an eigenvalue near 0 means a slow (or stalled) offset removal, a negative one drift to a
// limit. Also the emissions model's DC gains, flagged where their EGR-rate signs are not an engine's.
// Usage: hierarchicalmpc_gain_check [lpv_table_file] [N_e_rpm w_inj_mg ...]
#include <Eigen/Eigenvalues>
#include "dieselmpc/test_paths.hpp"
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <vector>

#include "dieselmpc/calibration/tables.hpp"
#include "dieselmpc/dieselairpath/parameters.hpp"
#include "dieselmpc/dieselairpath/steady_state.hpp"
#include "dieselmpc/hierarchicalmpc/airpath_mpc.hpp"
#include "dieselmpc/lpv/lpv_file.hpp"

namespace {
namespace ap = dieselmpc::airpath;
namespace hm = dieselmpc::hierarchicalmpc;

// First move of the FB MPC's unconstrained QP for a constant deviation δz (no free response), as −K·δz:
// the least-squares stack of section 4 (stage Q, terminal P = tw·Q on the settled deviation, R on the moves,
// R_z on their settled effect G·Δδv).
Eigen::Matrix2d fb_gain_at_rest(const hm::AirpathLpvModel& m, const Eigen::Matrix2d& G, int N, const Eigen::Vector2d& Q,
                                const Eigen::Vector2d& R, double tw, const Eigen::Vector2d& Rz) {
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(2 * N, 2 * N), F = Eigen::MatrixXd::Zero(2 * N, 2);
  std::vector<Eigen::Matrix2d> Qs{Eigen::Matrix2d::Identity()};
  for (int q = 1; q <= N; ++q) Qs.push_back(Eigen::Matrix2d::Identity() + m.A * Qs.back());
  const Eigen::Matrix2d Qd = Q.asDiagonal(), P = (tw * Q).asDiagonal();
  for (int j = 1; j <= N; ++j) {
    Eigen::MatrixXd Gam = Eigen::MatrixXd::Zero(2, 2 * N);
    for (int i = 0; i < j; ++i) Gam.block<2, 2>(0, 2 * i) = Qs[j - 1 - i] * m.B;
    H += Gam.transpose() * Qd * Gam;
    F += Gam.transpose() * Qd;
  }
  Eigen::MatrixXd T(2, 2 * N);
  for (int i = 0; i < N; ++i) T.block<2, 2>(0, 2 * i) = G;
  H += T.transpose() * P * T;
  F += T.transpose() * P;
  for (int i = 0; i < N; ++i)
    H.block<2, 2>(2 * i, 2 * i) += Eigen::Matrix2d(R.asDiagonal()) + G.transpose() * Rz.asDiagonal() * G;
  return H.ldlt().solve(F).topRows<2>();
}

Eigen::Vector2d steady_z(const ap::Parameters& P, double N, double w, double egr, double vgt) {
  const ap::Signals s = ap::solve_steady_state(P, ap::Inputs{N, w, egr, vgt}).signals;
  return {1e-3 * s.p_im_Pa, 100.0 * s.W_egr / (s.W_egr + s.W_c)};
}
}  // namespace

int main(int argc, char** argv) try {
  const char* lpv = argc > 1 ? argv[1] : DMPC_TEST_RESOURCES_DIR "/lpv/lpv_tables.txt";
  std::vector<std::pair<double, double>> points;
  for (int a = 2; a + 1 < argc; a += 2) points.emplace_back(std::atof(argv[a]), std::atof(argv[a + 1]));
  if (points.empty()) points = {{1400, 80}, {1400, 112}, {1700, 80}, {900, 50}, {1100, 150}, {1700, 170}, {2000, 200}};
  const hm::LpvTable table = hm::read_lpv_table_file(lpv);
  const ap::Parameters P = ap::load_parameters(DMPC_TEST_RESOURCES_DIR "/dieselairpath/engine_parameters.txt");
  const auto cal = dieselmpc::calibrate::BaselineCalibration::load(DMPC_TEST_RESOURCES_DIR "/calibration/baseline_calibration.csv");
  std::printf("table %s\n", lpv);
  std::printf("N_e w_inj | u_egr u_vgt | plant G [dp/degr dp/dvgt; dchi/degr dchi/dvgt] | model G | eig(Gp Gm^-1)\n");
  for (const auto& [N, w] : points) {
    const double egr = cal.u_egr_pct(N, w), vgt = cal.u_vgt_pct(N, w), d = 1.0;
    Eigen::Matrix2d Gp;
    Gp.col(0) = (steady_z(P, N, w, egr + d, vgt) - steady_z(P, N, w, egr - d, vgt)) / (2 * d);
    Gp.col(1) = (steady_z(P, N, w, egr, vgt + d) - steady_z(P, N, w, egr, vgt - d)) / (2 * d);
    const hm::AirpathLpvModel m = table.airpath_at(N, w);
    const Eigen::Matrix2d Gm = (Eigen::Matrix2d::Identity() - m.A).inverse() * m.B;
    const Eigen::Vector2cd ev = (Gp * Gm.inverse()).eigenvalues();
    // The FB MPC's integral action at rest (Δδz_0 = 0): its unconstrained first move is Δδv_0 = −K·δz; were
    // the plant to settle between moves, an offset would contract per sample by eig(I − G_p K). Old: the
    // first design (no terminal cost, Q = (0.04, 1), R = 5·10⁻³); new: the shipped defaults.
    const hm::AirpathMpcParameters dflt;
    const Eigen::Matrix2d K_old = fb_gain_at_rest(m, Gm, 10, {0.04, 1.0}, {5e-3, 5e-3}, 0.0, {0, 0});
    const Eigen::Matrix2d K_new = fb_gain_at_rest(m, Gm, dflt.horizon, dflt.Q_fb, dflt.R_fb, dflt.terminal_weight_fb, dflt.R_fb_output);
    const Eigen::Vector2cd e_old = (Eigen::Matrix2d::Identity() - Gp * K_old).eigenvalues();
    const Eigen::Vector2cd e_new = (Eigen::Matrix2d::Identity() - Gp * K_new).eigenvalues();
    std::printf("%5.0f %4.0f | FB at rest, offset contraction per sample eig(I - Gp K): old %.3f%+.3fi, %.3f%+.3fi; "
                "new %.3f%+.3fi, %.3f%+.3fi\n",
                N, w, e_old[0].real(), e_old[0].imag(), e_old[1].real(), e_old[1].imag(), e_new[0].real(),
                e_new[0].imag(), e_new[1].real(), e_new[1].imag());
    // The emissions model's DC gains in physical units: the EMPC trades along these. An engine's NOx falls
    // and its soot rises with the EGR rate; a table saying otherwise makes the EMPC raise NOx.
    const hm::EmissionsLpvModel e = table.emissions_at(N, w);
    const Eigen::Matrix<double, 2, 3> Ge = e.sigma_x.asDiagonal() * ((Eigen::Matrix2d::Identity() - e.A).inverse() * e.B) *
                                           e.sigma_u.cwiseInverse().asDiagonal();
    std::printf("%5.0f %4.0f | emissions DC: dNOx/dp %.2f, dNOx/dchi %.2f, dNOx/dw %.2f ppm per kPa, %%, mg; "
                "dsoot/dp %.4f, dsoot/dchi %.4f, dsoot/dw %.4f %%%s\n",
                N, w, Ge(0, 0), Ge(0, 1), Ge(0, 2), Ge(1, 0), Ge(1, 1), Ge(1, 2),
                Ge(0, 1) > 0 || Ge(1, 1) < 0 ? "  <- EGR-rate signs not those of an engine" : "");
    std::printf("%5.0f %4.0f | %5.1f %5.1f | [%7.3f %7.3f; %7.3f %7.3f] | [%7.3f %7.3f; %7.3f %7.3f] | %.3f%+.3fi, %.3f%+.3fi\n",
                N, w, egr, vgt, Gp(0, 0), Gp(0, 1), Gp(1, 0), Gp(1, 1), Gm(0, 0), Gm(0, 1), Gm(1, 0), Gm(1, 1),
                ev[0].real(), ev[0].imag(), ev[1].real(), ev[1].imag());
  }
  return 0;
} catch (const std::exception& e) {
  std::fprintf(stderr, "hierarchicalmpc_gain_check: %s\n", e.what());
  return 1;
}
