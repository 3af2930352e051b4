#pragma once
// The HierarchicalMPC controller object the FMU unit wraps: EMPC (outer, slow) over the airpath MPC
// (inner, fast), multi-rate inside, safe fallbacks, diagnostics and pointer-free state save/restore.
#include <string>
#include <vector>

#include "airpath/airpath_mpc.hpp"
#include "empc/empc.hpp"
#include "dieselmpc/lpv/lpv_table.hpp"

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
  int empc_samples = 0, airpath_samples = 0;  // how many sample instants of each loop this call's step held
  const char* message = "";     // the latest fallback reason (valid until the next step)
};

// Wall-clock solve times of one loop's QPs over the samples since reset. They measure the host, not the
// controller, so they are neither part of the saved state nor FMU outputs (a replay from a restored state
// could not repeat them); the FMU logs them at fmi2Terminate, benchmarks read them here.
struct SolveTimeStatistics {
  long samples = 0;
  double total_s = 0, max_s = 0;
  void add(double s) {
    samples += 1;
    total_s += s;
    if (s > max_s) max_s = s;
  }
};

struct ControllerOutput {
  Commands commands;
  Diagnostics diagnostics;
};

class HierarchicalController {
 public:
  // Copies the table; throws ParameterError when parameters and table sample times disagree.
  HierarchicalController(LpvTable table, ControllerParameters parameters);

  // Advances over the communication step [t, t + h) (t continuing the previous step's end): runs every
  // sample instant t0 + k·Ts of each loop that falls in it, in time order (EMPC first where both sample),
  // with the measurements and targets of time t held over the step; the outputs are the last sample's and
  // hold until the next (zero-order hold). Any h > 0 keeps both design rates: several samples per step
  // when h > Ts, none in most steps when h < Ts. docs/hierarchicalmpc.md section 5, "Timing".
  const ControllerOutput& step(double time_s, double step_s, const Measurements& meas, const Targets& targets);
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
  const SolveTimeStatistics& empc_solve_times() const { return empc_times_; }
  const SolveTimeStatistics& airpath_solve_times() const { return airpath_times_; }  // FF + FB per sample

 private:
  void run_empc(double instant_s, const Measurements& meas, const Targets& trg);
  void run_airpath(double instant_s, const Measurements& meas);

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
  SolveTimeStatistics empc_times_, airpath_times_;
};

}  // namespace dieselmpc::hierarchicalmpc
