// The three calibration steps of `dieselmpc calibrate` (docs/calibration.md): full-load curve by constrained
// maximisation of brake torque, baseline EGR/VGT calibration by a NOx / fuel-efficiency trade-off with a
// smoothness pass, and the torque <-> fuel map at the baseline positions. All optimisations use NLopt.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "dieselmpc/calibrate/engine_point.hpp"
#include "dieselmpc/calibration/tables.hpp"

namespace dieselmpc::calibrate {

struct FullLoadSettings {
  std::vector<double> speeds_rpm;     // the curve's speeds
  double lambda_min = 1.30;           // smoke limit on lambda_O
  double p_em_max_kPa = 300.0;        // exhaust-manifold pressure limit (absolute)
  double n_t_max_rpm = 105000.0;      // turbocharger speed limit
  double w_inj_max_mg = 250.0;        // fuel limit (injector / model range)
  double u_egr_max_pct = 80.0;        // EGR valve range searched (f_egr is flat above 80.06 %)
  double u_vgt_min_pct = 20.0, u_vgt_max_pct = 100.0;
  std::vector<double> start_vgt_pct{30, 50, 70, 90};  // multistart
  int max_evaluations = 800;          // per start
};

// Relative constraint violation the baseline optimisation accepts (COBYLA meets active constraints to about
// this accuracy): lambda_O, soot, p_em and n_t hold to 0.01 % of their bounds. The full-load points meet their
// limits exactly (the fuel is backed off by bisection).
inline constexpr double kFeasibilityTolerance = 1e-4;

struct BaselineSettings {
  std::vector<double> speeds_rpm;     // grid N_e axis
  std::vector<double> fuels_mg;       // grid w_inj axis
  // Objective per point, in grams of fuel per second (fuel-equivalent cost rate), divided by the fuel flow:
  //   J = k_NOx * m_NOx - P_e / (eta_ref * q_HV)  [+ smoothness penalty in the second pass]
  double k_NOx = 5.0;                 // g of fuel an engine-out g of NOx is worth
  double eta_ref = 0.42;              // brake efficiency that converts lost brake power into fuel
  // lambda_O >= lambda_min_full_load + margin(r), r = w_inj / w_inj_full_load(N_e):
  double lambda_margin_part_load = 0.50;  // margin at r = 0, falling linearly to
  double lambda_margin_full_load = 0.0;   // this at r = 1 (the full-load curve is at the smoke limit)
  double soot_max_mg_m3 = 15.0;       // soot bound, or soot_growth x the least EGR-closed soot if higher
  double soot_growth = 1.25;
  double u_vgt_preferred_pct = 65.0;  // the regularisation's VGT position
  double regularisation = 2e-3;       // weight of ((u_egr/100)^2 + ((u_vgt - preferred)/100)^2)
  double u_egr_max_pct = 70.0;       // below f_egr's saturation (80 %): headroom for the feedback
  // Actuator headroom left for the feedback controller; widened at a speed to include its full-load position.
  double u_vgt_min_pct = 30.0, u_vgt_max_pct = 95.0;
  double smoothness = 0.3;            // weight of the squared neighbour differences (per 100 % travel)
  int smoothing_sweeps = 3;
  std::vector<std::pair<double, double>> starts{{0, 50}, {20, 40}, {40, 60}, {10, 80}};  // (u_egr, u_vgt)
  int max_evaluations = 600;
};

struct RunSettings {
  unsigned threads = 2;
  std::function<void(const std::string&)> log;  // progress and warnings; may be empty
};

struct FullLoadResult {
  std::vector<FullLoadPoint> points;  // M_motoring filled in later by the torque map step
  std::vector<std::string> warnings;  // points where the optimiser struggled
  // Speeds where the plant injected less than requested at the optimum (its own limiter, kLimitPlant), as
  // "N rpm: requested R, injected I mg": the curve is at the injected fuel there.
  std::vector<std::string> plant_caps;
};
FullLoadResult compute_full_load(const SteadyPlant& e, const FullLoadSettings& s, const RunSettings& run);

struct BaselineResult {
  std::vector<BaselinePoint> points;  // speed-major
  std::vector<std::string> warnings;
  int infeasible = 0;                 // points where no start met every constraint (least violation kept)
};
// lambda_min_full_load: the full-load smoke limit (the margins are added to it).
BaselineResult compute_baseline(const SteadyPlant& e, const BaselineSettings& s, const FullLoadCurve& full_load,
                                double lambda_min_full_load, double p_em_max_kPa, double n_t_max_rpm,
                                const RunSettings& run);

// Torque on the grid (speeds x fuels; fuels[0] must be 0: the motoring row) with the actuator positions of
// the baseline calibration (full-load positions at and above the full-load fuel). Also returns the motoring
// torque per speed (w_inj -> 0 at the baseline positions of the lowest fuel).
// A map point below the full-load fuel that the plant cuts (its own smoke limiter at the interpolated baseline
// positions) keeps the plant's torque at that request, listed in plant_cuts. Where the torque then stops rising
// with the request, the map's full-load clamp at that speed is lowered to the last fuel before (what the plant
// delivers along the baseline positions), listed in clamp_lowered.
struct TorqueMapResult {
  Grid2D torque;
  std::vector<double> motoring_Nm;
  std::vector<double> fuel_clamp_mg;    // per speed: the full-load fuel, or lower where the plant's cut ends the rise
  std::vector<std::string> plant_cuts;  // "N_e = ..., w_inj = ... (injected X mg)"
  std::vector<std::string> clamp_lowered;
};
TorqueMapResult compute_torque_map(const SteadyPlant& e, const std::vector<double>& speeds_rpm,
                                   const std::vector<double>& fuels_mg, const FullLoadCurve& full_load,
                                   const BaselineCalibration& baseline, const RunSettings& run);

// Runs f(i) for i in [0, n) on `threads` threads; the first exception is rethrown after all have stopped.
void parallel_for(std::size_t n, unsigned threads, const std::function<void(std::size_t)>& f);

}  // namespace dieselmpc::calibrate
