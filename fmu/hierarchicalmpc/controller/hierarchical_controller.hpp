#pragma once
// The HierarchicalMPC controller object the FMU unit wraps: EMPC (outer, slow) over the airpath MPC
// (inner, fast), multi-rate inside, safe fallbacks, diagnostics and pointer-free state save/restore.
#include <string>
#include <vector>

#include "airpath/airpath_mpc.hpp"
#include "empc/empc.hpp"
#include "lpv/lpv_table.hpp"

namespace dieselmpc::hierarchicalmpc {

struct ControllerParameters {
  bool empc_enabled = true;  // false: the paper's baseline (look-up targets, fuel as demanded)
  EmpcParameters empc;
  AirpathMpcParameters airpath;
};

struct Measurements {
  double N_e_rpm = 0;
  double p_im_kPa = 0;
  double chi_egr_pct = 0;
  double NOx_ppm = 0;
  double soot_pct = 0;
};

struct Targets {
  double w_inj_trg_mg = 0;     // fuel demand
  double p_im_trg_kPa = 0;     // look-up targets (baseline calibration)
  double chi_egr_trg_pct = 0;
};

struct Commands {
  double u_egr_pct = 0;
  double u_vgt_pct = 0;  // % open, 100 = fully open
  double w_inj_adj_mg = 0;
  double p_im_trg_kPa = 0, chi_egr_trg_pct = 0;  // look-up targets, passed through
  double p_im_adj_kPa = 0, chi_egr_adj_pct = 0;  // EMPC-adjusted targets given to the airpath MPC
};

// Diagnostics of the last sample of each loop (held between samples), for the FMU outputs.
struct Diagnostics {
  int empc_status = 0;  // static_cast<int>(QpStatus); 0 = optimal
  int empc_iterations = 0;
  double empc_solve_time_s = 0;
  double soot_slack_pct = 0;
  bool empc_fallback = false;
  int airpath_ff_status = 0, airpath_fb_status = 0;
  int airpath_iterations = 0;  // FF + FB
  double airpath_solve_time_s = 0;
  bool airpath_fallback = false;
  double u_egr_ff_pct = 0, u_vgt_ff_pct = 0;  // feedforward part of the command (the rest is feedback)
  // An actuator sits at a position limit: the adjusted targets may be out of the plant's reach.
  bool airpath_limited = false;
  double empc_fallback_count = 0, airpath_fallback_count = 0;  // totals since reset
  bool empc_sampled = false, airpath_sampled = false;          // this call ran the loop
  bool sample_overrun = false;  // the call spanned more than one airpath sample (communication step > Ts)
  const char* message = "";     // the latest fallback reason (valid until the next step)
};

struct ControllerOutput {
  Commands commands;
  Diagnostics diagnostics;
};

class HierarchicalController {
 public:
  // Copies the table; throws ParameterError when parameters and table sample times disagree.
  HierarchicalController(LpvTable table, ControllerParameters parameters);

  // Called at every communication point t (non-decreasing). Runs the EMPC when t reaches its next sample
  // instant, then the airpath MPC likewise; outputs are held in between (zero-order hold). Any
  // communication step works; one that divides both sample times reproduces the design rates exactly.
  const ControllerOutput& step(double time_s, const Measurements& meas, const Targets& targets);
  const ControllerOutput& output() const { return out_; }

  void reset();
  void set_initial_actuators(double u_egr_pct, double u_vgt_pct) { airpath_.set_initial_actuators(u_egr_pct, u_vgt_pct); }

  // Flat state (version, size, then every member that evolves), restorable into an instance constructed
  // with the same parameters. restore_state throws ParameterError on a size/version mismatch.
  std::vector<double> save_state() const;
  void restore_state(const std::vector<double>& state);

  const ControllerParameters& parameters() const { return p_; }
  const LpvTable& table() const { return table_; }
  const Empc& empc() const { return empc_; }
  const AirpathMpc& airpath() const { return airpath_; }

 private:
  LpvTable table_;
  ControllerParameters p_;
  Empc empc_;
  AirpathMpc airpath_;
  ControllerOutput out_;
  bool started_ = false;
  double t0_ = 0, last_time_ = 0;
  double k_empc_ = 0, k_air_ = 0;  // index of the next sample of each loop (t = t0 + k·Ts)
  std::string message_;
  Eigen::Vector2d reach_bias_ = Eigen::Vector2d::Zero();  // the airpath's, for the next EMPC sample
};

}  // namespace dieselmpc::hierarchicalmpc
