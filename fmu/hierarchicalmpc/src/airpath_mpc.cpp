#include "dieselmpc/hierarchicalmpc/airpath_mpc.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <string>

namespace dieselmpc::hierarchicalmpc {
namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
void require(bool ok, const std::string& what) {
  if (!ok) throw ParameterError("airpath MPC parameter " + what);
}
bool finite2(const Eigen::Vector2d& v) { return std::isfinite(v[0]) && std::isfinite(v[1]); }
}  // namespace

void AirpathMpcParameters::validate() const {
  require(horizon >= 1 && horizon <= 200, "horizon must be in 1..200, got " + std::to_string(horizon));
  require(std::isfinite(sample_time_s) && sample_time_s > 0, "sample_time_s must be positive");
  require(Q_ff.allFinite() && (Q_ff.array() >= 0).all(), "Q_ff must be >= 0");
  require(R_ff.allFinite() && (R_ff.array() > 0).all(), "R_ff must be > 0");
  require(S_ff.allFinite() && (S_ff.array() >= 0).all(), "S_ff must be >= 0");
  require(Q_fb.allFinite() && (Q_fb.array() >= 0).all(), "Q_fb must be >= 0");
  require(R_fb.allFinite() && (R_fb.array() > 0).all(), "R_fb must be > 0");
  require(R_fb_output.allFinite() && (R_fb_output.array() >= 0).all(), "R_fb_output must be >= 0");
  require(std::isfinite(terminal_weight_ff) && terminal_weight_ff >= 0, "terminal_weight_ff must be finite and >= 0");
  require(std::isfinite(terminal_weight_fb) && terminal_weight_fb >= 0, "terminal_weight_fb must be finite and >= 0");
  const ActuatorLimits& l = limits;
  require(l.egr_min_pct < l.egr_max_pct && l.vgt_min_pct < l.vgt_max_pct, "limits: min must be below max");
  require(l.egr_rate_pct_per_s > 0 && l.vgt_rate_pct_per_s > 0, "limits: rate limits must be positive");
  require(ff_margin_pct >= 0 && 2 * ff_margin_pct < std::min(l.egr_max_pct - l.egr_min_pct, l.vgt_max_pct - l.vgt_min_pct),
          "ff_margin_pct must be >= 0 and leave a non-empty range");
  require(std::isfinite(reach_bias_time_constant_s) && reach_bias_time_constant_s > 0,
          "reach_bias_time_constant_s must be positive");
}

AirpathMpc::AirpathMpc(AirpathMpcParameters parameters) : p_(std::move(parameters)) {
  p_.validate();
  const int N = p_.horizon, n = 2 * N;
  ff_qp_.resize(n, 0, n);
  fb_qp_.resize(n, 0, n);
  ff_solver_.resize(n, 0, n);
  fb_solver_.resize(n, 0, n);
  for (Eigen::VectorXd* v : {&ff_z_, &ff_lambda_, &ff_mu_, &fb_z_, &fb_lambda_, &fb_mu_, &c_, &r_, &Qbar_, &Rbar_, &vref_})
    v->setZero(n);
  Gamma_.setZero(n, n);
  tmp_.setZero(n, n);
  ff_plan_.setZero(N, 2);
  Apow_.resize(N + 1);
  Qsum_.resize(N + 1);
}

void AirpathMpc::reset() {
  initialised_ = false;
  ff_warm_ = fb_warm_ = false;
}

void AirpathMpc::set_initial_actuators(double u_egr_pct, double u_vgt_pct) {
  initial_v_ << u_egr_pct, u_vgt_pct;
  have_initial_v_ = finite2(initial_v_);
}

void AirpathMpc::shift_blocks(Eigen::VectorXd& v, bool keep_last) {
  const Eigen::Index n = v.size();
  for (Eigen::Index i = 0; i + 2 < n; ++i) v[i] = v[i + 2];
  if (!keep_last && n >= 2) v.tail<2>().setZero();
}

bool AirpathMpc::settled_gains(const AirpathLpvModel& m) {
  // Beyond ρ(A) = 0.999 (a time constant of 50 s at 50 ms) the settled output is not a useful target.
  if (!(spectral_radius(m.A) < 0.999)) return false;
  const Eigen::Matrix2d inv = (Eigen::Matrix2d::Identity() - m.A).inverse();
  G_dc_ = inv * m.B;
  G_f_dc_ = inv * m.B_f;
  tail_ = m.A * inv;
  return G_dc_.allFinite() && G_f_dc_.allFinite() && tail_.allFinite();
}

bool AirpathMpc::run_ff(const AirpathLpvModel& m, const AirpathInput& in) {
  const int N = p_.horizon;
  const double Ts = p_.sample_time_s;
  const Eigen::Vector2d zref(in.p_im_ref_kPa, in.chi_egr_ref_pct);
  const Eigen::Vector2d d = m.B_f * (in.w_inj_mg - m.w_inj_ss_mg) - m.B * m.v_ss;
  Apow_[0].setIdentity();
  for (int q = 1; q <= N; ++q) Apow_[q] = m.A * Apow_[q - 1];
  // ẑ_j = c_j + Σ_{i<j} A^{j−1−i} B v_i with c_j = z_ss + Aʲ(ẑ_0 − z_ss) + Σ_{q<j} A^q d.
  Eigen::Vector2d acc = Eigen::Vector2d::Zero();
  Gamma_.setZero();
  for (int j = 1; j <= N; ++j) {
    acc += Apow_[j - 1] * d;
    c_.segment<2>(2 * (j - 1)) = m.z_ss + Apow_[j] * (z_hat_ - m.z_ss) + acc - zref;  // minus the reference
    for (int i = 0; i < j; ++i) Gamma_.block<2, 2>(2 * (j - 1), 2 * i) = Apow_[j - 1 - i] * m.B;
  }
  // Steady-state input of the model for the reference (least squares if B is near singular), clamped.
  const Eigen::Vector2d rhs = (Eigen::Matrix2d::Identity() - m.A) * (zref - m.z_ss) - m.B_f * (in.w_inj_mg - m.w_inj_ss_mg);
  const Eigen::Matrix2d BtB = m.B.transpose() * m.B + 1e-9 * Eigen::Matrix2d::Identity();
  Eigen::Vector2d v_ref = m.v_ss + BtB.ldlt().solve(m.B.transpose() * rhs);
  const Eigen::Vector2d lo = p_.limits.min().array() + p_.ff_margin_pct, hi = p_.limits.max().array() - p_.ff_margin_pct;
  v_ref = v_ref.cwiseMax(lo).cwiseMin(hi);
  if (!finite2(v_ref)) v_ref = v_ff_prev_;
  for (int j = 0; j < N; ++j) {
    Qbar_.segment<2>(2 * j) = p_.Q_ff;
    vref_.segment<2>(2 * j) = v_ref;
  }
  // H = 2(ΓᵀQ̄Γ + DᵀR̄D + S̄), f = 2(ΓᵀQ̄c − [R v_{−1}; 0] − S̄ v_ref).
  tmp_.noalias() = Qbar_.asDiagonal() * Gamma_;
  ff_qp_.H.noalias() = 2.0 * Gamma_.transpose() * tmp_;
  ff_qp_.f.noalias() = 2.0 * tmp_.transpose() * c_;
  for (int j = 0; j < N; ++j)
    for (int a = 0; a < 2; ++a) {
      const int k = 2 * j + a;
      ff_qp_.H(k, k) += 2.0 * (p_.R_ff[a] * (j + 1 < N ? 2.0 : 1.0) + p_.S_ff[a]);
      if (j + 1 < N) {
        ff_qp_.H(k, k + 2) -= 2.0 * p_.R_ff[a];
        ff_qp_.H(k + 2, k) -= 2.0 * p_.R_ff[a];
      }
      ff_qp_.f[k] -= 2.0 * p_.S_ff[a] * vref_[k];
      if (j == 0) ff_qp_.f[k] -= 2.0 * p_.R_ff[a] * v_ff_prev_[a];
      ff_qp_.xlb[k] = lo[a];
      ff_qp_.xub[k] = hi[a];
      // Rate rows: v_j − v_{j−1} within ±rate·Ts (v_{−1} = the last FF command).
      ff_qp_.A.row(k).setZero();
      ff_qp_.A(k, k) = 1.0;
      const double dv = p_.limits.rate()[a] * Ts;
      if (j == 0) {
        ff_qp_.lb[k] = v_ff_prev_[a] - dv;
        ff_qp_.ub[k] = v_ff_prev_[a] + dv;
      } else {
        ff_qp_.A(k, k - 2) = -1.0;
        ff_qp_.lb[k] = -dv;
        ff_qp_.ub[k] = dv;
      }
    }
  // Terminal cost: the model settled with the last planned input, e_∞ = G_dc v_{N−1} + c_∞.
  Eigen::Vector2d c_inf = Eigen::Vector2d::Zero();
  if (have_dc_) {
    c_inf = m.z_ss - G_dc_ * m.v_ss + G_f_dc_ * (in.w_inj_mg - m.w_inj_ss_mg) - zref;
    const Eigen::Matrix2d P = (p_.terminal_weight_ff * p_.Q_ff).asDiagonal();
    const int last = 2 * (N - 1);
    ff_qp_.H.block<2, 2>(last, last) += 2.0 * G_dc_.transpose() * P * G_dc_;
    ff_qp_.f.segment<2>(last) += 2.0 * G_dc_.transpose() * P * c_inf;
  }
  const bool warm = p_.warm_start && ff_warm_;
  if (warm) {
    shift_blocks(ff_z_, true);
    shift_blocks(ff_lambda_, false);
    shift_blocks(ff_mu_, false);
    ff_solver_.set_warm_start(ff_z_, empty_, ff_lambda_, ff_mu_);
  }
  const QpResult& r = ff_solver_.solve(ff_qp_, p_.qp, warm);
  if (!r.ok()) {
    ff_warm_ = false;
    return false;
  }
  ff_z_ = ff_solver_.x();
  ff_solver_.multipliers(ff_lambda_, ff_mu_);
  ff_warm_ = true;
  for (int j = 0; j < N; ++j) ff_plan_.row(j) = ff_z_.segment<2>(2 * j).transpose();
  ff_shortfall_ = have_dc_ ? Eigen::Vector2d(G_dc_ * ff_z_.tail<2>() + c_inf) : Eigen::Vector2d::Zero();
  return true;
}

bool AirpathMpc::run_fb(const AirpathLpvModel& m, const Eigen::Vector2d& dz, const Eigen::Vector2d& ddz0,
                        const Eigen::Vector2d& shortfall) {
  const int N = p_.horizon;
  const double Ts = p_.sample_time_s;
  const Eigen::Vector2d dv_prev = v_prev_ - v_ff_prev_;  // feedback part of the last command
  Qsum_[0].setIdentity();
  for (int q = 1; q <= N; ++q) Qsum_[q] = Eigen::Matrix2d::Identity() + m.A * Qsum_[q - 1];
  // δz_j = δz_k + (Q_j − I) Δδz_0 + Σ_{i<j} Q_{j−1−i} B Δδv_i (rate-based: no steady state needed). The
  // cost is on δz_j + r, r = the FF's shortfall: the plant's deviation from the FF model plus the model's
  // own distance from the target, i.e. the plant's predicted error, which must vanish at steady state.
  Gamma_.setZero();
  for (int j = 1; j <= N; ++j) {
    c_.segment<2>(2 * (j - 1)) = dz + (Qsum_[j] - Eigen::Matrix2d::Identity()) * ddz0 + shortfall;
    for (int i = 0; i < j; ++i) Gamma_.block<2, 2>(2 * (j - 1), 2 * i) = Qsum_[j - 1 - i] * m.B;
  }
  for (int j = 0; j < N; ++j) Qbar_.segment<2>(2 * j) = p_.Q_fb;
  tmp_.noalias() = Qbar_.asDiagonal() * Gamma_;
  fb_qp_.H.noalias() = 2.0 * Gamma_.transpose() * tmp_;
  fb_qp_.f.noalias() = 2.0 * tmp_.transpose() * c_;
  if (have_dc_) {
    // Terminal cost on the settled deviation, δz_∞ + r = δz_k + A(I−A)⁻¹Δδz_0 + r + G_dc Σ_i Δδv_i: at rest
    // it makes the integral action move along the model's steady-state gain.
    const Eigen::Matrix2d P = (p_.terminal_weight_fb * p_.Q_fb).asDiagonal();
    const Eigen::Matrix2d Ht = 2.0 * G_dc_.transpose() * P * G_dc_;
    const Eigen::Matrix2d Hr = 2.0 * G_dc_.transpose() * p_.R_fb_output.asDiagonal() * G_dc_;
    for (int i = 0; i < N; ++i) fb_qp_.H.block<2, 2>(2 * i, 2 * i) += Hr;
    const Eigen::Vector2d ft = 2.0 * G_dc_.transpose() * P * (dz + tail_ * ddz0 + shortfall);
    for (int i = 0; i < N; ++i) {
      for (int l = 0; l < N; ++l) fb_qp_.H.block<2, 2>(2 * i, 2 * l) += Ht;
      fb_qp_.f.segment<2>(2 * i) += ft;
    }
  }
  fb_qp_.A.setZero();
  const Eigen::Vector2d vmin = p_.limits.min(), vmax = p_.limits.max();
  for (int j = 0; j < N; ++j)
    for (int a = 0; a < 2; ++a) {
      const int k = 2 * j + a;
      fb_qp_.H(k, k) += 2.0 * p_.R_fb[a];
      // Total command v_j = v_ff,j + δv_{−1} + Σ_{i≤j} Δδv_i within the actuator range.
      for (int i = 0; i <= j; ++i) fb_qp_.A(k, 2 * i + a) = 1.0;
      fb_qp_.lb[k] = vmin[a] - ff_plan_(j, a) - dv_prev[a];
      fb_qp_.ub[k] = vmax[a] - ff_plan_(j, a) - dv_prev[a];
      // Total move v_j − v_{j−1} = Δv_ff,j + Δδv_j within ±rate·Ts.
      const double dff = ff_plan_(j, a) - (j == 0 ? v_ff_prev_[a] : ff_plan_(j - 1, a));
      const double dv = p_.limits.rate()[a] * Ts;
      fb_qp_.xlb[k] = -dv - dff;
      fb_qp_.xub[k] = dv - dff;
    }
  const bool warm = p_.warm_start && fb_warm_;
  if (warm) {
    shift_blocks(fb_z_, false);
    shift_blocks(fb_lambda_, false);
    shift_blocks(fb_mu_, false);
    fb_solver_.set_warm_start(fb_z_, empty_, fb_lambda_, fb_mu_);
  }
  const QpResult& r = fb_solver_.solve(fb_qp_, p_.qp, warm);
  if (!r.ok()) {
    fb_warm_ = false;
    return false;
  }
  fb_z_ = fb_solver_.x();
  fb_solver_.multipliers(fb_lambda_, fb_mu_);
  fb_warm_ = true;
  return true;
}

AirpathOutput AirpathMpc::step(const LpvTable& table, const AirpathInput& in) {
  AirpathOutput out;
  const auto t0 = std::chrono::steady_clock::now();
  auto finish = [&]() {
    out.u_egr_pct = v_prev_[0];
    out.u_vgt_pct = v_prev_[1];
    out.solve_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return out;
  };
  const Eigen::Vector2d vmin = p_.limits.min(), vmax = p_.limits.max();
  const Eigen::Vector2d lo = vmin.array() + p_.ff_margin_pct, hi = vmax.array() - p_.ff_margin_pct;
  if (!std::isfinite(in.N_e_rpm) || !std::isfinite(in.w_inj_mg)) {
    // No scheduling variable: hold the last command (or the initial position).
    if (!initialised_) v_prev_ = have_initial_v_ ? initial_v_.cwiseMax(vmin).cwiseMin(vmax) : Eigen::Vector2d(0.5 * (vmin + vmax));
    out.ff_fallback = out.fb_fallback = true;
    out.ff_status = out.fb_status = QpStatus::InvalidInput;
    out.message = "airpath MPC input N_e_rpm or w_inj_mg is not finite: actuators held";
    out.v_ff = v_ff_prev_;
    out.v_fb = v_prev_ - v_ff_prev_;
    return finish();
  }
  const AirpathLpvModel m = table.airpath_at(in.N_e_rpm, in.w_inj_mg);
  have_dc_ = settled_gains(m);
  ff_shortfall_.setZero();
  const Eigen::Vector2d z_meas(in.p_im_kPa, in.chi_egr_pct);
  const bool measured = finite2(z_meas);
  if (!initialised_) {
    z_hat_ = measured ? z_meas : m.z_ss;
    const Eigen::Vector2d v0 = have_initial_v_ ? initial_v_ : m.v_ss;
    v_prev_ = v0.cwiseMax(vmin).cwiseMin(vmax);
    v_ff_prev_ = v0.cwiseMax(lo).cwiseMin(hi);
    dz_prev_ = measured ? Eigen::Vector2d(z_meas - z_hat_) : Eigen::Vector2d::Zero();
    reach_bias_.setZero();
    ff_warm_ = fb_warm_ = false;
    initialised_ = true;
  }
  // Feedforward.
  const bool refs = std::isfinite(in.p_im_ref_kPa) && std::isfinite(in.chi_egr_ref_pct);
  if (!refs || !run_ff(m, in)) {
    for (int j = 0; j < p_.horizon; ++j) ff_plan_.row(j) = v_ff_prev_.transpose();
    out.ff_fallback = true;
    out.ff_status = refs ? ff_solver_.result().status : QpStatus::InvalidInput;
    out.message = refs ? "airpath FF MPC failed: feedforward held" : "airpath targets not finite: feedforward held";
    ff_warm_ = false;
  }
  out.ff_iterations = refs ? ff_solver_.result().iterations : 0;
  const Eigen::Vector2d v_ff0 = ff_plan_.row(0).transpose();
  // Feedback.
  Eigen::Vector2d dv = v_prev_ - v_ff_prev_;  // hold the feedback part unless the FB MPC improves on it
  Eigen::Vector2d dz = dz_prev_;
  if (!p_.feedback_enabled) {
    dv.setZero();
  } else if (!measured) {
    out.fb_fallback = true;
    out.fb_status = QpStatus::InvalidInput;
    out.message = "airpath measurement p_im or chi_egr not finite: feedback held";
  } else {
    dz = z_meas - z_hat_;
    if (run_fb(m, dz, dz - dz_prev_, ff_shortfall_)) {
      dv += fb_z_.head<2>();
    } else {
      out.fb_fallback = true;
      out.fb_status = fb_solver_.result().status;
      out.message = "airpath FB MPC failed: feedback held";
    }
    out.fb_iterations = fb_solver_.result().iterations;
  }
  // Limits and rates once more (no-op when the QPs succeeded; the safety net when they did not).
  const Eigen::Vector2d step_max = p_.limits.rate() * p_.sample_time_s;
  Eigen::Vector2d v = (v_ff0 + dv).cwiseMax(vmin).cwiseMin(vmax);
  v = v.cwiseMax(v_prev_ - step_max).cwiseMin(v_prev_ + step_max);
  out.v_ff = v_ff0;
  out.v_fb = v - v_ff0;
  out.ff_shortfall = ff_shortfall_;
  // A near-singular G_dc (an actuator without effect) would turn measurement noise into a huge bias.
  if (have_dc_ && measured && std::abs(G_dc_.determinant()) > 1e-9 * std::max(1.0, G_dc_.squaredNorm())) {
    const Eigen::Vector2d v_settled =
        m.v_ss + G_dc_.inverse() * (z_meas - m.z_ss - G_f_dc_ * (in.w_inj_mg - m.w_inj_ss_mg));
    const double a = std::min(1.0, p_.sample_time_s / p_.reach_bias_time_constant_s);
    if (finite2(v_settled)) reach_bias_ += a * (v - v_settled - reach_bias_);
  }
  out.reach_bias = reach_bias_;
  // 10⁻³ %: the interior-point solution stops that close to an active bound.
  out.at_limit = (v.array() <= vmin.array() + 1e-3).any() || (v.array() >= vmax.array() - 1e-3).any();
  // Memory for the next sample; the FF model advances with the FF command only.
  dz_prev_ = dz;
  v_prev_ = v;
  v_ff_prev_ = v_ff0;
  z_hat_ = m.z_ss + m.A * (z_hat_ - m.z_ss) + m.B * (v_ff0 - m.v_ss) + m.B_f * (in.w_inj_mg - m.w_inj_ss_mg);
  if (!finite2(z_hat_)) {
    z_hat_ = measured ? z_meas : m.z_ss;
    out.message = "airpath FF model state not finite: reset to the measurement";
  }
  return finish();
}

int AirpathMpc::state_size() const { return 16 + 12 * p_.horizon; }

void AirpathMpc::save_state(double* o) const {
  *o++ = initialised_; *o++ = have_initial_v_; *o++ = ff_warm_; *o++ = fb_warm_;
  for (const Eigen::Vector2d* v : {&initial_v_, &z_hat_, &v_ff_prev_, &v_prev_})
    for (int i = 0; i < 2; ++i) *o++ = (*v)[i];
  for (const Eigen::VectorXd* v : {&ff_z_, &ff_lambda_, &ff_mu_, &fb_z_, &fb_lambda_, &fb_mu_})
    for (Eigen::Index i = 0; i < v->size(); ++i) *o++ = (*v)[i];
  // dz_prev_ last.
  *o++ = dz_prev_[0];
  *o++ = dz_prev_[1];
  *o++ = reach_bias_[0];
  *o++ = reach_bias_[1];
}

void AirpathMpc::restore_state(const double* s) {
  initialised_ = *s++ != 0; have_initial_v_ = *s++ != 0; ff_warm_ = *s++ != 0; fb_warm_ = *s++ != 0;
  for (Eigen::Vector2d* v : {&initial_v_, &z_hat_, &v_ff_prev_, &v_prev_})
    for (int i = 0; i < 2; ++i) (*v)[i] = *s++;
  for (Eigen::VectorXd* v : {&ff_z_, &ff_lambda_, &ff_mu_, &fb_z_, &fb_lambda_, &fb_mu_})
    for (Eigen::Index i = 0; i < v->size(); ++i) (*v)[i] = *s++;
  dz_prev_[0] = *s++;
  dz_prev_[1] = *s++;
  reach_bias_[0] = *s++;
  reach_bias_[1] = *s++;
}

}  // namespace dieselmpc::hierarchicalmpc
