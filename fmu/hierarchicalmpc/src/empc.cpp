#include "dieselmpc/hierarchicalmpc/empc.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <string>

namespace dieselmpc::hierarchicalmpc {
namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr int kRowGroups = 6;  // soot, fuel, p_im band, chi_egr band, EGR reach, VGT reach (N rows each)

// Airpath samples per EMPC sample (the lag's per-sample pole is A_air^r); 1 if the table's times do not divide.
// The LPV soot model's one-step RMS residual in % at ρ (the fit report's normalised RMS × σ_soot), bilinear
// between the grid points like the models themselves, ρ clamped to the grid.
double soot_rms_at(const LpvTable& t, double N_e, double w) {
  auto bracket = [](const std::vector<double>& g, double x, int& i0, double& f) {
    i0 = 0;
    f = 0;
    if (g.size() < 2 || !(x > g.front())) return;
    if (x >= g.back()) { i0 = static_cast<int>(g.size()) - 2; f = 1; return; }
    while (g[i0 + 1] < x) ++i0;
    f = (x - g[i0]) / (g[i0 + 1] - g[i0]);
  };
  int i0, j0;
  double fi, fj;
  bracket(t.speeds_rpm(), N_e, i0, fi);
  bracket(t.fuels_mg(), w, j0, fj);
  auto at = [&](int i, int j) {
    i = std::min(i, t.num_speeds() - 1);
    j = std::min(j, t.num_fuels() - 1);
    const LpvPoint& p = t.point(i, j);
    return p.fit.emissions_rms[1] * p.emissions.sigma_x[1];
  };
  return (1 - fi) * ((1 - fj) * at(i0, j0) + fj * at(i0, j0 + 1)) + fi * ((1 - fj) * at(i0 + 1, j0) + fj * at(i0 + 1, j0 + 1));
}

void require(bool ok, const std::string& what) {
  if (!ok) throw ParameterError("EMPC parameter " + what);
}
}  // namespace

void check_empc_table(const LpvTable& table) {
  if (table.emissions_state().is_log(0))
    throw ParameterError(
        "EMPC: the LPV table's NOx state is log(NOx + offset) (emissions_state), but the EMPC prices NOx linearly; "
        "identify the table with a linear NOx state (no --log-nox)");
}

int airpath_steps_per_sample(const LpvTable& table) {
  const double r = table.sample_time_emissions_s / table.sample_time_airpath_s;
  return std::isfinite(r) && r >= 1 ? static_cast<int>(std::lround(r)) : 1;
}

Eigen::Vector2d predicted_airpath_lag(const AirpathLpvModel& air, int airpath_steps) {
  Eigen::Matrix2d Ar = Eigen::Matrix2d::Identity();
  for (int q = 0; q < airpath_steps; ++q) Ar = Ar * air.A;
  Eigen::Vector2d lag;
  for (int c = 0; c < 2; ++c) lag[c] = std::clamp(Ar(c, c), 0.0, 0.999);
  return lag;
}

void EmpcParameters::validate() const {
  require(horizon >= 1 && horizon <= 200, "horizon must be in 1..200, got " + std::to_string(horizon));
  require(prediction_horizon >= 0 && prediction_horizon <= 1000,
          "prediction_horizon must be in 0..1000 (0: the horizon), got " + std::to_string(prediction_horizon));
  require(std::isfinite(sample_time_s) && sample_time_s > 0, "sample_time_s must be positive");
  require(std::isfinite(alpha) && alpha >= 0, "alpha must be finite and >= 0");
  require(std::isfinite(beta) && beta >= 0, "beta must be finite and >= 0");
  require(std::isfinite(gamma) && gamma >= 0, "gamma must be finite and >= 0");
  require(std::isfinite(eta) && eta >= 0, "eta must be finite and >= 0");
  require(std::isfinite(zeta) && zeta > 0, "zeta must be finite and > 0 (it prices the soot slack)");
  require(R.allFinite() && (R.array() > 0).all(), "R must be positive (it makes the QP strictly convex in the rates)");
  require(std::isfinite(soot_max_pct) || !soot_limit_enabled, "soot_max_pct must be finite when the soot limit is on");
  require(std::isfinite(soot_margin_rms) && soot_margin_rms >= 0, "soot_margin_rms must be finite and >= 0");
  require(std::isfinite(soot_fuel_min_fraction) && soot_fuel_min_fraction > 0 && soot_fuel_min_fraction <= fuel_max_fraction,
          "soot_fuel_min_fraction must satisfy 0 < soot_fuel_min_fraction <= fuel_max_fraction");
  require(std::isfinite(fuel_min_fraction) && std::isfinite(fuel_max_fraction) && fuel_min_fraction > 0 &&
              fuel_min_fraction <= fuel_max_fraction,
          "fuel_min_fraction/fuel_max_fraction must satisfy 0 < min <= max");
  require(p_im_band_kPa > 0 && chi_egr_band_pct > 0, "p_im_band_kPa and chi_egr_band_pct must be positive");
  require(p_im_min_kPa < p_im_max_kPa && chi_egr_min_pct < chi_egr_max_pct, "target limits must satisfy min < max");
  require(actuator_min.allFinite() && actuator_max.allFinite() && (actuator_min.array() < actuator_max.array()).all(),
          "actuator_min/actuator_max must be finite with min < max");
  require(!model_window_pct.array().isNaN().any() && (model_window_pct.array() > 0).all(),
          "model_window_pct must be positive (+inf for no window)");
  require(!ff_window_pct.array().isNaN().any() && (ff_window_pct.array() > 0).all(),
          "ff_window_pct must be positive (+inf for no window)");
}

Empc::Empc(EmpcParameters parameters) : p_(std::move(parameters)) {
  p_.validate();
  const int N = p_.horizon, Np = p_.cost_horizon();
  qp_.resize(4 * N, 0, kRowGroups * N);
  solver_.resize(4 * N, 0, kRowGroups * N);
  warm_z_.setZero(4 * N);
  warm_lambda_.setZero(kRowGroups * N);
  warm_mu_.setZero(4 * N);
  Qsum_.resize(Np + 1);
  QB_.resize(Np);
  G_.resize(static_cast<std::size_t>(N) * N);
  nox_effect_sum_.resize(Np + 1);
  lag_weight_.resize(Np);
  x_free_.resize(N);
  X_pred_.setZero(N, 2);
  U_plan_.setZero(N, 3);
  eps_plan_.setZero(N);
}

void Empc::reset() {
  initialised_ = false;
  have_warm_ = false;
  have_model_next_ = false;
}

void Empc::condense(const EmissionsLpvModel& m, const AirpathLpvModel& air, const EmpcInput& in, int airpath_steps) {
  const int N = p_.horizon, Np = p_.cost_horizon();
  const Eigen::Vector3d& su = m.sigma_u;
  const Eigen::Vector2d& sx = m.sigma_x;
  // The measured x_k in the model's state coordinates (log soot with a format-2 table; x_prev_ is kept in them).
  const Eigen::Vector2d xk = m.state.to_state(Eigen::Vector2d(in.NOx_ppm, in.soot_pct));
  dx0_ = (xk - x_prev_).cwiseQuotient(sx);  // Δx_0 = x̃_k − x̃_{k−1} (x_ss cancels at fixed ρ)
  if (p_.free_response_from_model)  // the model's own increment, not the plant's (0 until a solve predicted one)
    dx0_ = have_model_next_ ? Eigen::Vector2d((x_model_next_ - x_prev_).cwiseQuotient(sx)) : Eigen::Vector2d::Zero();
  Qsum_[0].setIdentity();
  for (int q = 1; q <= Np; ++q) Qsum_[q] = Eigen::Matrix2d::Identity() + m.A * Qsum_[q - 1];
  for (int q = 0; q < Np; ++q) QB_[q] = sx.asDiagonal() * (Qsum_[q] * m.B);
  // A format-3 table's output terms (docs/identify.md "Soot scheduled on λ") are not in the prediction: λ̂ and the NOx
  // term's EGR rate are read at the measurement and held over the horizon, like ρ, and a held output term drops out of
  // the velocity form (which restarts from the measured emissions every sample), so the QP is the format-2 table's.
  // Moving the soot term with the plan was measured on the study (session 10: three of the four C/D peak-soot cells
  // lost) and removed (docs/hierarchicalmpc.md section 2).
  // The emissions model's inputs: the adjusted targets at once (paper), or the actual p_im, chi_egr that
  // approach them from the measurement with the airpath model's poles (predict_airpath_lag):
  // Δũ^act_i = e_i + Σ_{l≤i} W_{i−l} Δũ_l, e_i = a^i (1−a)(u_{k−1} − z_meas)/σ_u (the lag's own approach).
  Eigen::Vector2d lag = Eigen::Vector2d::Zero();
  Eigen::Vector2d z_meas(u_prev_[0], u_prev_[1]);
  if (p_.predict_airpath_lag && std::isfinite(in.p_im_kPa) && std::isfinite(in.chi_egr_pct)) {
    lag = predicted_airpath_lag(air, airpath_steps);
    z_meas << in.p_im_kPa, in.chi_egr_pct;
  }
  // The lag weights W_d once per sample (N pow calls per channel, not one per (j, l, i)), the same numbers.
  for (int d = 0; d < Np; ++d)
    for (int c = 0; c < 3; ++c)
      lag_weight_[d][c] = c == 2 ? (d == 0 ? 1.0 : 0.0) : (1 - lag[c]) * std::pow(lag[c], d);
  // G_{j,l} = Σ_{d<j−l} QB_{j−l−1−d} W_d depends on j − l only (Toeplitz): each distinct block once, summed in the
  // order of the sum over i = l + d, then copied down its diagonal. The blocks hold for j > N too (the lag keeps
  // approaching the held plan), and nox_effect_sum_[k] = Σ_{k'≤k} [G_{l+k',l}]_NOx prices NOx up to N_p.
  nox_effect_sum_[0].setZero();
  for (int k = 1; k <= Np; ++k) {
    Eigen::Matrix<double, 2, 3> g = Eigen::Matrix<double, 2, 3>::Zero();
    for (int d = 0; d < k; ++d)
      for (int c = 0; c < 3; ++c) g.col(c) += QB_[k - 1 - d].col(c) * lag_weight_[d][c];
    nox_effect_sum_[k] = nox_effect_sum_[k - 1] + g.row(0);
    for (int l = 0; l + k <= N; ++l) G_[static_cast<std::size_t>(l + k - 1) * N + l] = g;
  }
  for (int j = 1; j <= N; ++j) {
    Eigen::Vector2d x = xk + sx.cwiseProduct((Qsum_[j] - Eigen::Matrix2d::Identity()) * dx0_);
    for (int i = 0; i < j; ++i) {
      Eigen::Vector3d e = Eigen::Vector3d::Zero();
      for (int c = 0; c < 2; ++c) e[c] = lag_weight_[i][c] * (u_prev_[c] - z_meas[c]) / su[c];
      x += QB_[j - 1 - i] * e;
    }
    x_free_[j - 1] = x;
  }
  auto G = [&](int j, int l) -> const Eigen::Matrix<double, 2, 3>& { return G_[static_cast<std::size_t>(j - 1) * N + l]; };

  qp_.H.setZero();
  qp_.f.setZero();
  qp_.A.setZero();
  // Quadratic tracking of p_im and chi_egr over j = 0..N_p−1: u_j = u_{k−1} + σ_u Σ_{i≤min(j,N−1)} Δũ_i (held after
  // the last move).
  const double e_p = in.p_im_trg_kPa - u_prev_[0], e_c = in.chi_egr_trg_pct - u_prev_[1];
  for (int i = 0; i < N; ++i) {
    for (int l = 0; l < N; ++l) {
      const double cnt = Np - std::max(i, l);
      qp_.H(3 * i, 3 * l) += 2 * p_.alpha * su[0] * su[0] * cnt;
      qp_.H(3 * i + 1, 3 * l + 1) += 2 * p_.beta * su[1] * su[1] * cnt;
    }
    qp_.f[3 * i] += -2 * p_.alpha * su[0] * e_p * (Np - i);
    qp_.f[3 * i + 1] += -2 * p_.beta * su[1] * e_c * (Np - i);
    // γ (w_trg − w_j): linear, the argument is ≥ 0 by the fuel constraint.
    qp_.f[3 * i + 2] += -p_.gamma * su[2] * (Np - i);
    for (int c = 0; c < 3; ++c) qp_.H(3 * i + c, 3 * i + c) += 2 * p_.R[c];
  }
  // η NOx_j over j = 1..N_p: linear in Δũ; NOx_j = NOx_free_j + Σ_{l<min(j,N)} [G_{j,l}]_NOx Δũ_l.
  for (int l = 0; l < N; ++l) qp_.f.segment<3>(3 * l) += p_.eta * nox_effect_sum_[Np - l].transpose();
  // ζ ε_j: the N soot rows stand for the N_p cost samples, so each slack is priced ζ N_p / N (the soot limit as stiff
  // against the other terms, which sum over N_p, as in the paper's problem; bit for bit the paper's at N_p = N).
  for (int j = 1; j <= N; ++j) qp_.f[3 * N + j - 1] = Np == N ? p_.zeta : p_.zeta * Np / N;

  // Constraint tightening against the model's error: soot_margin_rms × the LPV soot model's one-step RMS
  // residual at ρ_k (the identification's fit report, in the soot state's units), applied in the state.
  // With a log soot state the limit is the same linear row in log space, log(soot + s₀) ≤ log(soot_max + s₀)
  // − margin, scaled by d soot/d state at the limit (soot_max + s₀) so that ε_j stays in % opacity at the limit
  // and ζ keeps its meaning; with a linear state the scale is 1 and the row is the paper's.
  const double soot_limit_state = m.state.to_state(1, p_.soot_max_pct) - soot_margin_state();
  tightened_soot_limit_pct_ = m.state.to_physical(1, soot_limit_state);
  const double soot_row_scale = m.state.slope(1, soot_limit_state);
  // Rows: [0,N) soot_j ≤ soot_max + ε_j, [N,2N) fuel band, [2N,3N) p_im band, [3N,4N) chi_egr band.
  for (int j = 1; j <= N; ++j) {
    const int r = j - 1;
    for (int i = 0; i < j; ++i) qp_.A.block<1, 3>(r, 3 * i) = soot_row_scale * G(j, i).row(1);
    qp_.A(r, 3 * N + r) = -1.0;
    const double soot_free = x_free_[j - 1][1];
    qp_.lb[r] = -kInf;
    qp_.ub[r] = p_.soot_limit_enabled ? soot_row_scale * (soot_limit_state - soot_free) : kInf;
  }
  auto band = [](double target, double width, double lo_lim, double hi_lim, double& lo, double& hi) {
    lo = std::max(lo_lim, target - width);
    hi = std::min(hi_lim, target + width);
    if (lo > hi) lo = hi = std::clamp(target, lo_lim, hi_lim);  // target outside the reachable range
  };
  double p_lo, p_hi, c_lo, c_hi;
  band(in.p_im_trg_kPa, p_.p_im_band_kPa, p_.p_im_min_kPa, p_.p_im_max_kPa, p_lo, p_hi);
  band(in.chi_egr_trg_pct, p_.chi_egr_band_pct, p_.chi_egr_min_pct, p_.chi_egr_max_pct, c_lo, c_hi);
  for (int j = 0; j < N; ++j) {
    for (int i = 0; i <= j; ++i) {
      qp_.A(N + j, 3 * i + 2) = su[2];
      qp_.A(2 * N + j, 3 * i) = su[0];
      qp_.A(3 * N + j, 3 * i + 1) = su[1];
    }
    qp_.lb[N + j] = p_.fuel_min_fraction * in.w_inj_trg_mg - u_prev_[2];
    qp_.ub[N + j] = p_.fuel_max_fraction * in.w_inj_trg_mg - u_prev_[2];
    qp_.lb[2 * N + j] = p_lo - u_prev_[0];
    qp_.ub[2 * N + j] = p_hi - u_prev_[0];
    qp_.lb[3 * N + j] = c_lo - u_prev_[1];
    qp_.ub[3 * N + j] = c_hi - u_prev_[1];
  }
  // Reach rows [4N, 6N): v_j = v_ss + b + M(z_j − z_ss − G_f(w_j − w_ss)), M = G_dc⁻¹: the positions at
  // which the airpath model settles at the adjusted z_j = (p_im, chi_egr) and fuel w_j, plus the measured
  // bias b. On every j: with a row on the plan's end only, the economic plan kept postponing its return
  // into reach and stayed out (EGR at 100 %, 0.9 kPa off); the price is that targets on the way are held
  // to steady-state reach too, which bends tip-in transients (docs, section 3).
  const Eigen::Matrix2d I = Eigen::Matrix2d::Identity();
  Eigen::Matrix2d M = Eigen::Matrix2d::Zero();
  Eigen::Vector2d MGf = Eigen::Vector2d::Zero();
  bool reach = p_.reachability_enabled && spectral_radius(air.A) < 0.999;
  if (reach) {
    const Eigen::Matrix2d G = (I - air.A).inverse() * air.B;
    // A singular gain (an actuator without effect) leaves nothing to constrain.
    reach = std::abs(G.determinant()) > 1e-9 * std::max(1.0, G.squaredNorm());
    if (reach) {
      M = G.inverse();
      MGf = M * ((I - air.A).inverse() * air.B_f);
    }
  }
  const Eigen::Vector2d bias = in.actuator_bias_pct.allFinite() ? in.actuator_bias_pct : Eigen::Vector2d::Zero();
  // The fuel the reach is judged at: the adjusted fuel w_j, where the fuel cut is an economic decision (no soot
  // limit: the EMPC may settle there); the demanded fuel under the soot limit, whose cut is a transient lever
  // against soot: judged at the cut fuel, the reach pulled the p_im target down by 23-29 kPa on the WHTC's
  // tip-ins (less boost asked for exactly when soot needs air; docs, section 3).
  const bool reach_at_demand = p_.soot_limit_enabled;
  auto positions = [&](double p, double chi, double w) {
    return Eigen::Vector2d(air.v_ss + bias + M * Eigen::Vector2d(p - air.z_ss[0], chi - air.z_ss[1]) -
                           MGf * ((reach_at_demand ? in.w_inj_trg_mg : w) - air.w_inj_ss_mg));
  };
  const Eigen::Vector2d v_prev = positions(u_prev_[0], u_prev_[1], u_prev_[2]);
  const Eigen::Vector2d v_trg = positions(in.p_im_trg_kPa, in.chi_egr_trg_pct, in.w_inj_trg_mg);
  // Positions within the limits and within the model's window around v_ss, widened to the look-up target's.
  // The window holds for the positions with the bias (the plant's, ±model_window_pct) and without it (the
  // FF model's own, ±ff_window_pct): with the first alone, EMPC-B's p_im target after the step/ramp tip-out
  // (12 kPa above the look-up's) needed u_egr < 0 in the FF model; the FF sat at its 2 % edge, the bias
  // (measured through the model's 8x too weak dp_im/du_egr) no longer held the plant's valve in the window,
  // the valve went to 25-65 % where the plant's EGR gain is 2.5-6x the model's, and the loop limit-cycled
  // (800 % EGR travel in 10 s for B, C and D; docs, section 9.8).
  const Eigen::Vector2d v_lo = p_.actuator_min.cwiseMax(air.v_ss - p_.model_window_pct)
                                   .cwiseMax(air.v_ss + bias - p_.ff_window_pct)
                                   .cwiseMin(v_trg);
  const Eigen::Vector2d v_hi = p_.actuator_max.cwiseMin(air.v_ss + p_.model_window_pct)
                                   .cwiseMin(air.v_ss + bias + p_.ff_window_pct)
                                   .cwiseMax(v_trg);
  for (int a = 0; a < 2; ++a)
    for (int j = 0; j < N; ++j) {
      const int r = (4 + a) * N + j;
      for (int i = 0; i <= j; ++i) {
        qp_.A(r, 3 * i) = M(a, 0) * su[0];
        qp_.A(r, 3 * i + 1) = M(a, 1) * su[1];
        qp_.A(r, 3 * i + 2) = reach_at_demand ? 0.0 : -MGf[a] * su[2];
      }
      qp_.lb[r] = reach ? v_lo[a] - v_prev[a] : -kInf;
      qp_.ub[r] = reach ? v_hi[a] - v_prev[a] : kInf;
    }
  for (int j = 0; j < N; ++j) {
    qp_.xlb[3 * N + j] = 0.0;  // ε ≥ 0
    qp_.xub[3 * N + j] = kInf;
  }
}

const QpProblem& Empc::build(const LpvTable& table, const EmpcInput& in) {
  check_empc_table(table);  // here too, not only in HierarchicalController: a direct user would price log NOx
  const Eigen::Vector2d x_save = x_prev_;
  const Eigen::Vector3d u_save = u_prev_;
  if (!initialised_) {
    x_prev_ = table.emissions_state().to_state(Eigen::Vector2d(in.NOx_ppm, in.soot_pct));
    u_prev_ << in.p_im_trg_kPa, in.chi_egr_trg_pct, in.w_inj_trg_mg;
  }
  soot_rms_state_ = soot_rms_at(table, in.N_e_rpm, in.w_inj_trg_mg);
  condense(table.emissions_at(in.N_e_rpm, in.w_inj_trg_mg), table.airpath_at(in.N_e_rpm, in.w_inj_trg_mg), in,
           airpath_steps_per_sample(table));
  x_prev_ = x_save;
  u_prev_ = u_save;
  return qp_;
}

void Empc::prepare_warm_start() {
  // Shift the last plan by one sample: Δũ_i ← Δũ_{i+1} (last 0), ε and the row multipliers likewise.
  const int N = p_.horizon;
  for (int i = 0; i + 1 < N; ++i) {
    warm_z_.segment<3>(3 * i) = warm_z_.segment<3>(3 * i + 3);
    warm_z_[3 * N + i] = warm_z_[3 * N + i + 1];
    warm_mu_.segment<3>(3 * i) = warm_mu_.segment<3>(3 * i + 3);
    warm_mu_[3 * N + i] = warm_mu_[3 * N + i + 1];
    for (int g = 0; g < kRowGroups; ++g) warm_lambda_[g * N + i] = warm_lambda_[g * N + i + 1];
  }
  warm_z_.segment<3>(3 * (N - 1)).setZero();
  warm_mu_.segment<3>(3 * (N - 1)).setZero();
}

void Empc::extract(const EmissionsLpvModel& m, const EmpcInput& /*in*/) {
  // X_pred_ in physical units; the model's own next state (free_response_from_model) in its coordinates.
  const int N = p_.horizon;
  const Eigen::VectorXd& z = solver_.x();
  Eigen::Vector3d u = u_prev_;
  for (int j = 0; j < N; ++j) {
    u += m.sigma_u.cwiseProduct(z.segment<3>(3 * j));
    U_plan_.row(j) = u.transpose();
  }
  for (int j = 1; j <= N; ++j) {
    Eigen::Vector2d x = x_free_[j - 1];
    for (int i = 0; i < j; ++i) x += G_[static_cast<std::size_t>(j - 1) * N + i] * z.segment<3>(3 * i);
    if (j == 1) x_model_next_ = x;  // the model's own next state (free_response_from_model)
    X_pred_.row(j - 1) = m.state.to_physical(x).transpose();
  }
  eps_plan_ = z.tail(N);
}

EmpcOutput Empc::step(const LpvTable& table, const EmpcInput& in) {
  check_empc_table(table);  // a table the EMPC cannot use is an error, not a measurement to fall back on
  EmpcOutput out;
  const auto t0 = std::chrono::steady_clock::now();
  auto fallback = [&](const char* why, QpStatus st) {
    // Safe input: the calibrated look-up targets and the demanded fuel (the paper's baseline), or the
    // last applied values where even those are not finite.
    const bool finite_targets = std::isfinite(in.p_im_trg_kPa) && std::isfinite(in.chi_egr_trg_pct) &&
                                std::isfinite(in.w_inj_trg_mg);
    out.p_im_adj_kPa = finite_targets ? in.p_im_trg_kPa : u_prev_[0];
    out.chi_egr_adj_pct = finite_targets ? in.chi_egr_trg_pct : u_prev_[1];
    out.w_inj_adj_mg = finite_targets ? in.w_inj_trg_mg : u_prev_[2];
    out.status = st;
    out.fallback = true;
    out.message = why;
    if (finite_targets) {
      u_prev_ << out.p_im_adj_kPa, out.chi_egr_adj_pct, out.w_inj_adj_mg;
      if (std::isfinite(in.NOx_ppm) && std::isfinite(in.soot_pct)) {
        x_prev_ = table.emissions_state().to_state(Eigen::Vector2d(in.NOx_ppm, in.soot_pct));
        initialised_ = true;
      }
    }
    have_warm_ = false;
    have_model_next_ = false;
    out.solve_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return out;
  };
  if (!std::isfinite(in.N_e_rpm)) return fallback("EMPC input N_e_rpm is not finite", QpStatus::InvalidInput);
  if (!std::isfinite(in.w_inj_trg_mg) || in.w_inj_trg_mg < 0)
    return fallback("EMPC input w_inj_trg_mg is not finite or negative", QpStatus::InvalidInput);
  if (!std::isfinite(in.p_im_trg_kPa)) return fallback("EMPC input p_im_trg_kPa is not finite", QpStatus::InvalidInput);
  if (!std::isfinite(in.chi_egr_trg_pct)) return fallback("EMPC input chi_egr_trg_pct is not finite", QpStatus::InvalidInput);
  if (!std::isfinite(in.NOx_ppm)) return fallback("EMPC measurement NOx_ppm is not finite", QpStatus::InvalidInput);
  if (!std::isfinite(in.soot_pct)) return fallback("EMPC measurement soot_pct is not finite", QpStatus::InvalidInput);
  if (!initialised_) {
    x_prev_ = table.emissions_state().to_state(Eigen::Vector2d(in.NOx_ppm, in.soot_pct));
    u_prev_ << in.p_im_trg_kPa, in.chi_egr_trg_pct, in.w_inj_trg_mg;
    initialised_ = true;
    have_warm_ = false;
    have_model_next_ = false;
  }
  const EmissionsLpvModel m = table.emissions_at(in.N_e_rpm, in.w_inj_trg_mg);
  soot_rms_state_ = soot_rms_at(table, in.N_e_rpm, in.w_inj_trg_mg);
  condense(m, table.airpath_at(in.N_e_rpm, in.w_inj_trg_mg), in, airpath_steps_per_sample(table));
  const bool warm = p_.warm_start && have_warm_;
  if (warm) {
    prepare_warm_start();
    solver_.set_warm_start(warm_z_, empty_, warm_lambda_, warm_mu_);
  }
  const QpResult* res = &solver_.solve(qp_, p_.qp, warm);
  // The soot limit not met within the paper's fuel authority (the plan needs slack) while the measured soot is
  // above the tightened limit: the same sample once more with the soot limit's authority. The measurement in
  // the condition keeps the deep cut off where only the free response's one-increment extrapolation predicts
  // a violation (section 9.9's loop: on the step/ramp fuel step at 2.6 % soot it limit-cycled EMPC-D).
  const int N = p_.horizon;
  constexpr double kSlackUsed_pct = 1e-3;
  const double tightened_limit = tightened_soot_limit_pct_;
  if (res->ok() && p_.soot_limit_enabled && p_.soot_fuel_min_fraction < p_.fuel_min_fraction &&
      (p_.soot_fuel_release_on_prediction || in.soot_pct > tightened_limit) &&
      solver_.x().tail(N).maxCoeff() > kSlackUsed_pct) {
    const int first_iterations = res->iterations;
    for (int j = 0; j < N; ++j) qp_.lb[N + j] = p_.soot_fuel_min_fraction * in.w_inj_trg_mg - u_prev_[2];
    solver_.set_warm_start_primal(solver_.x());  // from the first solve's plan
    res = &solver_.solve(qp_, p_.qp, true);
    out.iterations = first_iterations;  // the second solve's are added below
  }
  const QpResult& r = *res;
  out.iterations += r.iterations;
  out.status = r.status;
  if (!r.ok()) {
    const int it = out.iterations;  // both solves, when the soot limit's re-solve ran
    EmpcOutput o = fallback(r.message[0] ? r.message.data() : to_string(r.status), r.status);
    o.iterations = it;
    return o;
  }
  extract(m, in);
  warm_z_ = solver_.x();
  solver_.multipliers(warm_lambda_, warm_mu_);
  have_warm_ = true;
  out.p_im_adj_kPa = U_plan_(0, 0);
  out.chi_egr_adj_pct = U_plan_(0, 1);
  out.w_inj_adj_mg = U_plan_(0, 2);
  out.soot_slack_pct = eps_plan_.maxCoeff();
  u_prev_ = U_plan_.row(0).transpose();
  x_prev_ = m.state.to_state(Eigen::Vector2d(in.NOx_ppm, in.soot_pct));
  have_model_next_ = true;  // x_model_next_: set by extract
  out.solve_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

int Empc::state_size() const { return 10 + (8 + kRowGroups) * p_.horizon; }

void Empc::save_state(double* o) const {
  const int n = 4 * p_.horizon;
  *o++ = initialised_ ? 1.0 : 0.0;
  *o++ = x_prev_[0]; *o++ = x_prev_[1];
  *o++ = u_prev_[0]; *o++ = u_prev_[1]; *o++ = u_prev_[2];
  *o++ = have_warm_ ? 1.0 : 0.0;
  *o++ = have_model_next_ ? 1.0 : 0.0;
  *o++ = x_model_next_[0]; *o++ = x_model_next_[1];
  for (int i = 0; i < n; ++i) *o++ = warm_z_[i];
  for (Eigen::Index i = 0; i < warm_lambda_.size(); ++i) *o++ = warm_lambda_[i];
  for (int i = 0; i < n; ++i) *o++ = warm_mu_[i];
}

void Empc::restore_state(const double* s) {
  const int n = 4 * p_.horizon;
  initialised_ = *s++ != 0.0;
  x_prev_[0] = *s++; x_prev_[1] = *s++;
  u_prev_[0] = *s++; u_prev_[1] = *s++; u_prev_[2] = *s++;
  have_warm_ = *s++ != 0.0;
  have_model_next_ = *s++ != 0.0;
  x_model_next_[0] = *s++; x_model_next_[1] = *s++;
  for (int i = 0; i < n; ++i) warm_z_[i] = *s++;
  for (Eigen::Index i = 0; i < warm_lambda_.size(); ++i) warm_lambda_[i] = *s++;
  for (int i = 0; i < n; ++i) warm_mu_[i] = *s++;
}

}  // namespace dieselmpc::hierarchicalmpc
