#pragma once
// The shipped closed loop (resources/systems/closed_loop.ssd: DieselAirpath + EmissionsNN + EmissionsPhysics +
// HierarchicalMPC) laid out in a scratch folder with the built FMUs and a tuning, run through the master
// with the plant's defaults (actuator dynamics on), and the tracking figures of the last seconds.
#include <filesystem>
#include <functional>
#include <string>

namespace dieselmpc::systems_test {

struct TrackingRun {
  std::string tuning = "baseline";  // resources/hierarchicalmpc/<tuning>.ssv
  double stop_s = 20;
  double settle_window_s = 4;       // figures over [stop − window, stop]
  std::function<double(double)> N_e_rpm, w_inj_trg_mg;
};

struct TrackingFigures {
  // Largest |plant − adjusted target| over the window, and |final mean − final target|.
  double p_im_max_err_kPa = 0, chi_egr_max_err_pct = 0;
  double p_im_mean_err_kPa = 0, chi_egr_mean_err_pct = 0;
  // Actuator travel Σ|Δu| over the window: a limit cycle shows as travel that does not die out.
  double u_egr_travel_pct = 0, u_vgt_travel_pct = 0;
  double u_egr_pct = 0, u_vgt_pct = 0;  // final commands
  double p_im_kPa = 0, p_im_adj_kPa = 0, p_im_trg_kPa = 0, chi_egr_pct = 0, chi_egr_adj_pct = 0, chi_egr_trg_pct = 0;
  double airpath_limited_s = 0;      // time with the FMU's airpath_limited diagnostic on, in the window
  double qp_not_optimal_samples = 0;  // communication points with any QP status != 0
  double fallbacks = 0;
  std::string summary() const;
};

TrackingFigures run_tracking(const TrackingRun& run);

}  // namespace dieselmpc::systems_test
