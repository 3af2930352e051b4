#include "dieselmpc/hierarchicalmpc/hierarchical_controller.hpp"

#include <algorithm>
#include <cmath>

namespace dieselmpc::hierarchicalmpc {
namespace {
constexpr double kStateVersion = 2.0;
constexpr int kHeader = 2;        // version, size
constexpr int kControllerState = 31;

void check_sample_time(double parameter, double table, const char* what) {
  if (std::abs(parameter - table) > 1e-9 * std::max(1.0, table))
    throw ParameterError(std::string(what) + " (" + std::to_string(parameter) +
                         " s) differs from the sample time the LPV table was identified at (" + std::to_string(table) +
                         " s)");
}

// The EMPC's reachable range is the FF's: the airpath limits less the margin kept for the FB.
ControllerParameters with_airpath_reach(ControllerParameters p) {
  p.empc.actuator_min = p.airpath.limits.min().array() + p.airpath.ff_margin_pct;
  p.empc.actuator_max = p.airpath.limits.max().array() - p.airpath.ff_margin_pct;
  return p;
}
}  // namespace

HierarchicalController::HierarchicalController(LpvTable table, ControllerParameters parameters)
    : table_(std::move(table)), p_(with_airpath_reach(std::move(parameters))), empc_(p_.empc), airpath_(p_.airpath) {
  table_.validate();
  check_empc_table(table_);
  check_sample_time(p_.empc.sample_time_s, table_.sample_time_emissions_s, "EMPC sample_time_s");
  check_sample_time(p_.airpath.sample_time_s, table_.sample_time_airpath_s, "airpath MPC sample_time_s");
  const double ratio = p_.empc.sample_time_s / p_.airpath.sample_time_s;
  if (ratio < 1.0 - 1e-9 || std::abs(ratio - std::round(ratio)) > 1e-6)
    throw ParameterError("EMPC sample time must be an integer multiple of the airpath MPC sample time (ratio " +
                         std::to_string(ratio) + ")");
}

void HierarchicalController::reset() {
  empc_.reset();
  airpath_.reset();
  out_ = ControllerOutput{};
  started_ = false;
  k_empc_ = k_air_ = 0;
  reach_bias_.setZero();
  empc_times_ = airpath_times_ = SolveTimeStatistics{};
}

const ControllerOutput& HierarchicalController::step(double t, double h, const Measurements& meas,
                                                     const Targets& trg) {
  Diagnostics& d = out_.diagnostics;
  Commands& c = out_.commands;
  d.empc_sampled = d.airpath_sampled = false;
  d.empc_samples = d.airpath_samples = 0;
  if (!started_) {
    started_ = true;
    t0_ = t;
    last_time_ = t;
    k_empc_ = k_air_ = 0;
    c.p_im_adj_kPa = trg.p_im_trg_kPa;
    c.chi_egr_adj_pct = trg.chi_egr_trg_pct;
    c.w_inj_adj_mg = trg.w_inj_trg_mg;
  }
  const double Ts_e = p_.empc.sample_time_s, Ts_a = p_.airpath.sample_time_s;
  const double tol = 1e-6 * Ts_a;  // absorbs round-off of communication times like 0.01·k
  c.p_im_trg_kPa = trg.p_im_trg_kPa;
  c.chi_egr_trg_pct = trg.chi_egr_trg_pct;
  // Between EMPC samples the demand may fall: never inject more than demanded nor below the band.
  auto clamp_fuel_to_demand = [&] {
    if (std::isfinite(trg.w_inj_trg_mg))
      c.w_inj_adj_mg = std::clamp(c.w_inj_adj_mg, p_.empc.fuel_floor_fraction() * trg.w_inj_trg_mg,
                                  p_.empc.fuel_max_fraction * trg.w_inj_trg_mg);
  };

  if (!p_.empc_enabled) {
    // Baseline: look-up targets and the demanded fuel, continuously.
    c.p_im_adj_kPa = trg.p_im_trg_kPa;
    c.chi_egr_adj_pct = trg.chi_egr_trg_pct;
    c.w_inj_adj_mg = trg.w_inj_trg_mg;
  }
  // Every sample instant t0 + k·Ts of either loop in [t, t + h), in time order; where both loops sample at
  // one instant the EMPC runs first, so its targets reach the airpath MPC at once. The inputs are those of
  // the communication point t (held over the step), the outputs the last sample's (held until the next).
  const double t_end = t + h - tol;
  bool empc_in_step = false;
  for (;;) {
    const double next_empc = p_.empc_enabled ? t0_ + k_empc_ * Ts_e : HUGE_VAL;
    const double next_air = t0_ + k_air_ * Ts_a;
    const double instant = std::min(next_empc, next_air);
    if (!(instant < t_end)) break;
    if (next_empc <= instant + tol) {
      run_empc(instant, meas, trg);
      // The QP meets its fuel band only to its tolerance (-1e-12 mg at zero demand): the command sent is in it.
      clamp_fuel_to_demand();
      k_empc_ += 1;
      empc_in_step = true;
    } else if (p_.empc_enabled) {
      clamp_fuel_to_demand();
    }
    if (next_air <= instant + tol) {
      run_airpath(instant, meas);
      k_air_ += 1;
    }
  }
  if (p_.empc_enabled && !empc_in_step) clamp_fuel_to_demand();
  last_time_ = t;
  d.message = message_.c_str();
  return out_;
}

void HierarchicalController::run_empc(double instant, const Measurements& meas, const Targets& trg) {
  Diagnostics& d = out_.diagnostics;
  Commands& c = out_.commands;
  EmpcInput in;
  in.N_e_rpm = meas.N_e_rpm;
  in.w_inj_trg_mg = trg.w_inj_trg_mg;
  in.p_im_trg_kPa = trg.p_im_trg_kPa;
  in.chi_egr_trg_pct = trg.chi_egr_trg_pct;
  in.NOx_ppm = meas.NOx_ppm;
  in.soot_pct = meas.soot_pct;
  in.actuator_bias_pct = reach_bias_;
  in.p_im_kPa = meas.p_im_kPa;
  in.chi_egr_pct = meas.chi_egr_pct;
  const EmpcOutput e = empc_.step(table_, in);
  c.p_im_adj_kPa = e.p_im_adj_kPa;
  c.chi_egr_adj_pct = e.chi_egr_adj_pct;
  c.w_inj_adj_mg = e.w_inj_adj_mg;
  d.empc_status = static_cast<int>(e.status);
  d.empc_iterations = e.iterations;
  d.empc_solve_time_s = e.solve_time_s;
  empc_times_.add(e.solve_time_s);
  d.soot_slack_pct = e.soot_slack_pct;
  d.empc_fallback = e.fallback;
  d.empc_sampled = true;
  d.empc_samples += 1;
  if (e.fallback) {
    d.empc_fallback_count += 1;
    message_ = std::string("EMPC at t = ") + std::to_string(instant) + " s: " + e.message + " (look-up targets applied)";
  }
}

void HierarchicalController::run_airpath(double instant, const Measurements& meas) {
  Diagnostics& d = out_.diagnostics;
  Commands& c = out_.commands;
  AirpathInput in;
  in.N_e_rpm = meas.N_e_rpm;
  in.w_inj_mg = c.w_inj_adj_mg;
  in.p_im_ref_kPa = c.p_im_adj_kPa;
  in.chi_egr_ref_pct = c.chi_egr_adj_pct;
  in.p_im_kPa = meas.p_im_kPa;
  in.chi_egr_pct = meas.chi_egr_pct;
  const AirpathOutput a = airpath_.step(table_, in);
  c.u_egr_pct = a.u_egr_pct;
  c.u_vgt_pct = a.u_vgt_pct;
  d.airpath_ff_status = static_cast<int>(a.ff_status);
  d.airpath_fb_status = static_cast<int>(a.fb_status);
  d.airpath_iterations = a.ff_iterations + a.fb_iterations;
  d.airpath_solve_time_s = a.solve_time_s;
  airpath_times_.add(a.solve_time_s);
  d.airpath_fallback = a.ff_fallback || a.fb_fallback;
  d.u_egr_ff_pct = a.v_ff[0];
  d.u_vgt_ff_pct = a.v_ff[1];
  d.airpath_limited = a.at_limit;
  reach_bias_ = a.reach_bias;
  d.airpath_sampled = true;
  d.airpath_samples += 1;
  if (d.airpath_fallback) {
    d.airpath_fallback_count += 1;
    message_ = std::string("airpath MPC at t = ") + std::to_string(instant) + " s: " + a.message;
  }
}

std::vector<double> HierarchicalController::save_state() const {
  const int size = kHeader + kControllerState + empc_.state_size() + airpath_.state_size();
  std::vector<double> s;
  s.reserve(size);
  s.push_back(kStateVersion);
  s.push_back(size);
  const Commands& c = out_.commands;
  const Diagnostics& d = out_.diagnostics;
  for (double v : {double(started_), t0_, last_time_, k_empc_, k_air_, c.u_egr_pct, c.u_vgt_pct, c.w_inj_adj_mg,
                   c.p_im_trg_kPa, c.chi_egr_trg_pct, c.p_im_adj_kPa, c.chi_egr_adj_pct, double(d.empc_status),
                   double(d.empc_iterations), d.empc_solve_time_s, d.soot_slack_pct, double(d.empc_fallback),
                   double(d.airpath_ff_status), double(d.airpath_fb_status), double(d.airpath_iterations),
                   d.airpath_solve_time_s, double(d.airpath_fallback), double(d.empc_fallback_count),
                   double(d.airpath_fallback_count), double(d.empc_sampled), double(d.airpath_sampled),
                   d.u_egr_ff_pct, d.u_vgt_ff_pct, double(d.airpath_limited), reach_bias_[0], reach_bias_[1]})
    s.push_back(v);
  s.resize(size);
  empc_.save_state(s.data() + kHeader + kControllerState);
  airpath_.save_state(s.data() + kHeader + kControllerState + empc_.state_size());
  return s;
}

void HierarchicalController::restore_state(const std::vector<double>& s) {
  const int size = kHeader + kControllerState + empc_.state_size() + airpath_.state_size();
  if (s.size() < 2 || s[0] != kStateVersion || s[1] != size || static_cast<int>(s.size()) != size)
    throw ParameterError("HierarchicalMPC state: expected version " + std::to_string(int(kStateVersion)) + " with " +
                         std::to_string(size) + " values, got " + std::to_string(s.size()) +
                         " values (version " + (s.empty() ? std::string("?") : std::to_string(s[0])) +
                         "): saved with other horizons or another build");
  const double* v = s.data() + kHeader;
  Commands& c = out_.commands;
  Diagnostics& d = out_.diagnostics;
  started_ = v[0] != 0; t0_ = v[1]; last_time_ = v[2]; k_empc_ = v[3]; k_air_ = v[4];
  c.u_egr_pct = v[5]; c.u_vgt_pct = v[6]; c.w_inj_adj_mg = v[7]; c.p_im_trg_kPa = v[8]; c.chi_egr_trg_pct = v[9];
  c.p_im_adj_kPa = v[10]; c.chi_egr_adj_pct = v[11];
  d.empc_status = int(v[12]); d.empc_iterations = int(v[13]); d.empc_solve_time_s = v[14]; d.soot_slack_pct = v[15];
  d.empc_fallback = v[16] != 0; d.airpath_ff_status = int(v[17]); d.airpath_fb_status = int(v[18]);
  d.airpath_iterations = int(v[19]); d.airpath_solve_time_s = v[20]; d.airpath_fallback = v[21] != 0;
  d.empc_fallback_count = std::int32_t(v[22]); d.airpath_fallback_count = std::int32_t(v[23]); d.empc_sampled = v[24] != 0;
  d.airpath_sampled = v[25] != 0;
  d.u_egr_ff_pct = v[26]; d.u_vgt_ff_pct = v[27]; d.airpath_limited = v[28] != 0;
  reach_bias_ << v[29], v[30];
  d.empc_samples = d.airpath_samples = 0;
  message_.clear();
  d.message = message_.c_str();
  empc_.restore_state(s.data() + kHeader + kControllerState);
  airpath_.restore_state(s.data() + kHeader + kControllerState + empc_.state_size());
}

}  // namespace dieselmpc::hierarchicalmpc
