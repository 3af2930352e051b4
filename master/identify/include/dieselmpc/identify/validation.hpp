// Validation of the identified LPV models against the co-simulation (paper Fig. 8): the first 600 s of the
// WHTC (denormalised by the cycle driver against the calibration's full-load curve and torque->fuel map),
// driving plant + emissions FMU and the LPV models with the same speed, fuel and look-up-table signals.
//
// What drives what (our reading of the paper, Sec. 2.2):
//  * co-simulation, closed loop (the paper's: its GT-Power model ran under airpath control): plant + emissions
//    FMU under the HierarchicalMPC FMU in its baseline tuning (empc_enabled = false: it tracks the look-up
//    targets p_im_trg, chi_egr_trg with EGR and VGT), on the table being validated; N_e and the fuel demand from
//    the cycle.
//    Open loop (ValidationConfig::controller.fmu empty): EGR and VGT at the baseline calibration's positions for
//    the current (N_e, w_inj), the look-up feedforward that reaches the targets at steady state only.
//  * LPV emissions model, free run from the co-simulation's initial state, scheduled on ρ_k = (N_e, w_inj):
//      "targets": u = (p_im_trg, chi_egr_trg, w_inj) from the look-up tables — the paper's wording ("both models
//                 respond to the same ... target intake manifold pressure, and target EGR rate");
//      "actual":  u = the co-simulation's p_im, chi_egr and w_inj — isolates the emissions model's own error.
//      "lagged targets": u = the look-up targets through the airpath lag the EMPC tunings predict with
//                 (EmpcParameters::predict_airpath_lag, hierarchicalmpc::predicted_airpath_lag at ρ_k), from the
//                 co-simulation's initial p_im, chi_egr: û_k = a∘û_{k−1} + (1 − a)∘u_trg,k. What the EMPC's
//                 prediction feeds the model, without the measurement it restarts from at every sample.
//      "airpath model": u = the LPV airpath model's own free run below (p_im, chi_egr from the commands the plant
//                 got): both LPV models chained, fed only what the controller knows (its commands, N_e, w_inj);
//                 it sees the tip-ins' deficit where the actuators saturate, which the targets cannot carry.
//  * LPV airpath model, free run: v = the EGR/VGT positions the plant got (the controller's commands, or the
//    look-up positions), w_inj and ρ as above; compared on p_im, chi_egr.
//  Every reading feeds its u to the model's format-3 output terms too (soot g(λ̂), the NOx EGR term), not only to its
//  state equation: only the "actual" reading sees the measured airpath (score_lpv_readings).
// Stepping a scheduled model: x_{k+1} = x_ss(ρ_k) + σ_x(ρ_k)∘[Ã(ρ_k) x̃_k + B̃(ρ_k) ũ_k], with x̃_k, ũ_k
// normalised at ρ_k — the LPV form of the paper with the model frozen over one sample.
#pragma once

#include <string>
#include <vector>

#include "dieselmpc/identify/plant_mapping.hpp"
#include "dieselmpc/lpv/lpv_table.hpp"
#include "dieselmpc/plot/figure.hpp"

namespace dieselmpc::identify {

struct ValidationConfig {
  SystemConfig system;
  ControllerConfig controller;  // fmu empty: open loop on the look-up positions
  std::string table_file;       // the validated table, given to the controller as its lpv_file (closed loop)
  std::string calibration_dir;  // full_load_curve.csv, torque_fuel_map.csv, baseline_calibration.csv (closed
                                // loop: also the controller's targets_file)
  std::string cycle_file;       // the normalised WHTC (default: the project's cycles/whtc.csv)
  bool ftp = false;             // the cycle file is an FTP (cycles::load_ftp; default file cycles/ftp_hd.csv), not a WHTC
  double duration_s = 600;      // compared span, after the warm-up; <= 0: the whole cycle
  double warmup_s = 20;         // the first record held before (the plant starts at its steady state)
};

struct ValidationTrace {
  std::vector<double> t_s, N_e, w_inj, u_egr, u_vgt, p_im_trg, chi_trg;
  std::vector<double> nox, soot, p_im, chi;                       // co-simulation (EMPC samples for NOx, soot)
  std::vector<double> lambda_O;  // the plant's oxygen-fuel ratio (its output lambda_O; NaN for a plant without it)
  std::vector<double> nox_lpv_trg, soot_lpv_trg;                  // LPV emissions, u = targets
  std::vector<double> nox_lpv_act, soot_lpv_act;                  // LPV emissions, u = co-simulation values
  std::vector<double> nox_lpv_lag, soot_lpv_lag;                  // LPV emissions, u = lagged targets
  std::vector<double> nox_lpv_air, soot_lpv_air;                  // LPV emissions, u = airpath LPV model
  std::vector<double> t_air_s, p_im_air, chi_air, p_im_lpv, chi_lpv;  // airpath samples
};

struct ValidationResult {
  ValidationTrace trace;
  double mae_nox_trg = 0, mae_soot_trg = 0;  // [ppm], [%]
  double mae_nox_act = 0, mae_soot_act = 0;
  double mae_nox_lag = 0, mae_soot_lag = 0;
  double mae_nox_air = 0, mae_soot_air = 0;
  double mae_p_im = 0, mae_chi = 0;          // airpath model [kPa], [%]
  double mean_nox = 0, mean_soot = 0;        // co-simulation means, for scale
  std::string description;                   // scenario facts (cycle, clamping, baseline source)
  bool closed_loop = false;
};

ValidationResult validate_on_whtc(const hierarchicalmpc::LpvTable& table, const ValidationConfig& cfg);

// The co-simulation's record at every airpath sample k = 0..n (t_k = k Ts_air), as validate_on_whtc takes it.
struct CoSimulationRecord {
  std::vector<double> N_e_rpm, w_inj_mg;      // the schedule (w_inj: the fuel the plant got)
  std::vector<double> u_egr_pct, u_vgt_pct;   // the commands the plant got over [t_k, t_{k+1})
  std::vector<double> p_im_kPa, chi_egr_pct;  // the measured airpath
  std::vector<double> nox_ppm, soot_pct, lambda_O;
  std::vector<double> p_im_trg_kPa, chi_egr_trg_pct;  // the look-up targets at (N_e, w_inj)
};
// The LPV models' readings of a record (the header comment's four, and the airpath model's free run); the first
// warmup_s are run but not compared. Each reading feeds its one airpath u to both the model's state equation and its
// format-3 output terms (soot g(λ̂), the NOx EGR term): only the "actual" reading sees the measured airpath.
// Fills every field but description and closed_loop. Throws std::invalid_argument on signals of unequal length.
ValidationResult score_lpv_readings(const hierarchicalmpc::LpvTable& table, const CoSimulationRecord& record,
                                    double warmup_s);

// The paper's Fig. 8 as a figure of the project's plot library (master/plot): NOx, soot, p_im, chi_egr,
// co-simulation against the LPV models; save with plot::save_png / save_svg.
plot::Figure validation_figure(const ValidationResult& r);
// CSV of the traces at the EMPC sample time.
void write_validation_csv(const std::string& path, const ValidationResult& r);

}  // namespace dieselmpc::identify
