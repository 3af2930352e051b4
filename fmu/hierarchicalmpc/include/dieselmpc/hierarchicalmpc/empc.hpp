#pragma once
// The economic MPC of the paper (problem "modified emission MPC", Sec. 3.1): rate-based LPV emissions
// prediction with the extended state (Δx, x̃_{j−1}, ũ_{j−1}), matrices at ρ_k held over the horizon,
// condensed into a dense QP in z = (Δũ_0 … Δũ_{N−1}, ε_1 … ε_N). Formulation: docs/hierarchicalmpc.md.
#include <Eigen/Dense>
#include <limits>
#include <stdexcept>
#include <vector>

#include "dieselmpc/lpv/lpv_table.hpp"
#include "dieselmpc/hierarchicalmpc/qp_solver.hpp"

namespace dieselmpc::hierarchicalmpc {

class ParameterError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct EmpcParameters {
  int horizon = 10;            // N: the plan's moves Δũ_0 … Δũ_{N−1} and the soot rows j = 1..N
  // N_p ≥ N: the samples the stage cost is summed over, with the plan held after its last move (u_j = u_{N−1} for
  // j ≥ N; prediction horizon N_p, control horizon N). 0 = N, the paper's problem. The QP keeps its size: the moves
  // and the soot rows stay N's, each row's slack priced ζ N_p / N. Why (issue 12): a target move persists after the
  // horizon, and over 1 s the LPV model's NOx answer is its first samples', whose sign differs from its settled gain
  // at many points (docs/hierarchicalmpc.md 9.11).
  int prediction_horizon = 0;
  int cost_horizon() const { return prediction_horizon > horizon ? prediction_horizon : horizon; }
  double sample_time_s = 0.1;  // must equal the emissions LPV sample time
  // Stage cost, physical units (see the doc for the scaling rationale):
  double alpha = 2e-3;  // [1/kPa²]   α (p_im_trg − p_im_adj)²
  double beta = 2e-2;   // [1/%²]     β (chi_egr_trg − chi_egr_adj)²
  double gamma = 0.2;   // [1/mg]     γ (w_inj_trg − w_inj_adj), ≥ 0 by the fuel constraint
  double eta = 1e-3;    // [1/ppm]    η NOx
  double zeta = 10.0;   // [1/%]      ζ ε (soot slack)
  Eigen::Vector3d R = Eigen::Vector3d(0.5, 0.5, 0.5);  // on the normalised rates Δũ (dimensionless)
  bool soot_limit_enabled = false;
  double soot_max_pct = 5.0;
  double fuel_min_fraction = 0.9;  // 0.9 w_trg ≤ w_adj ≤ 1.0 w_trg
  double fuel_max_fraction = 1.0;
  // The soot limit's own fuel authority (issue 12): when the soot rows cannot be met within fuel_min_fraction
  // (the solve needs slack), the sample is solved again with w_adj ≥ soot_fuel_min_fraction·w_trg. So the deeper
  // cut serves the soot limit only, never the NOx price (with it as the plain bound, EMPC-D cut fuel for NOx and
  // limit-cycled on the step/ramp fuel step). ≥ fuel_min_fraction: no extra authority.
  double soot_fuel_min_fraction = 0.9;
  // The lowest fuel fraction the EMPC may command: soot_fuel_min_fraction with the soot limit on, else
  // fuel_min_fraction (the clamps between EMPC samples use it).
  double fuel_floor_fraction() const {
    return soot_limit_enabled ? std::min(fuel_min_fraction, soot_fuel_min_fraction) : fuel_min_fraction;
  }
  // Where the paper is silent: the adjusted targets stay within a band around the look-up targets and
  // within what the airpath can reach, so the inner loop is never asked for the impossible.
  double p_im_band_kPa = 40.0;
  double chi_egr_band_pct = 15.0;
  double p_im_min_kPa = 80.0, p_im_max_kPa = 400.0;
  double chi_egr_min_pct = 0.0, chi_egr_max_pct = 60.0;
  // Steady-state reachability: every planned adjusted (p_im, chi_egr) must be the settled output of the
  // airpath LPV model for actuator positions within [actuator_min, actuator_max] (EGR %, VGT % open) at the
  // adjusted fuel, after adding the measured bias (EmpcInput::actuator_bias_pct). The controller sets the
  // range from the airpath MPC's limits less its feedforward margin. If the look-up target itself needs
  // positions outside, the range is widened to include them (always feasible).
  bool reachability_enabled = true;
  Eigen::Vector2d actuator_min = Eigen::Vector2d(2.0, 22.0), actuator_max = Eigen::Vector2d(98.0, 98.0);
  // ... and within ±model_window_pct of the table's steady-state positions v_ss (the calibration the model
  // was linearised at; (EGR, VGT) in %-points, +inf = no window). The airpath model is one linearisation per
  // (N_e, w_inj); the plant's EGR valve is not linear: at 1400 rpm its dp_im/du_egr is 0 above ~80 % open and
  // 2-6x the model's below 50 % (hierarchicalmpc_gain_check), which the airpath FB cannot absorb (limit
  // cycle). The VGT's gain stays within 10 % of the model's, so it gets no window by default.
  Eigen::Vector2d model_window_pct = Eigen::Vector2d(10.0, std::numeric_limits<double>::infinity());
  // ... and the same positions without the bias (where the FF places its command in the model) within
  // ±ff_window_pct of v_ss. With the bias window alone, a target the FF model reaches only far outside its
  // range saturated the FF and the FB limit-cycled on the step/ramp tip-out (EMPC-B, C, D). 20 %-points: the
  // EMPC-D fuel-step test passes for 15-25 and fails for 10 (the window pins its EGR position) and 30.
  Eigen::Vector2d ff_window_pct = Eigen::Vector2d(20.0, std::numeric_limits<double>::infinity());
  // Airpath lag in the emissions prediction (issue 12). The LPV emissions model maps the *actual* p_im and
  // chi_egr to NOx and soot (it is identified from them), while the EMPC decides *targets*. false: the
  // paper's reading, actual = adjusted target at once. true: the actual values start at the measured ones
  // and approach the planned targets with the airpath model's own poles at ρ_k (diagonal of A_air^r,
  // r = Ts_empc / Ts_air): ẑ_j = a ẑ_{j−1} + (1 − a) u_j, ẑ_{−1} = measured. On the cycles' tip-ins p_im
  // lags its target by ~36 kPa (turbo), which the paper's reading credits with ~8 % less soot at once.
  bool predict_airpath_lag = false;
  // The soot rows hold soot_j ≤ soot_max − soot_margin_rms·e(ρ_k) + ε_j, with e the LPV soot model's one-step
  // RMS residual at ρ_k (% opacity, the identification's fit report). 0: the paper's limit as it is. A
  // constraint placed exactly at the limit puts the measured soot on both sides of it under model error.
  double soot_margin_rms = 0.0;
  // Free response from the model's own increment (issue 12). false: the paper's Δx₀ = x̃_k − x̃_{k−1}, the
  // measured increment, extrapolated over the horizon by (Q_j − I)Δx₀. true: Δx₀ is the increment the model
  // itself predicted for this sample at the last one (its x̂_k − x_{k−1}, with the move then applied); the
  // measurement still sets the level x_k. The NN answers a target move within one sample and with other gains
  // than the LPV model, and the model's large off-diagonal Ã turned that measured increment into a predicted
  // soot excursion the soot rows then acted on: a loop through the plant (docs/hierarchicalmpc.md 9.10).
  bool free_response_from_model = false;
  // When the soot limit's fuel authority is released. false: the plan within the paper's bound needs slack *and*
  // the measured soot is above the tightened limit (one sample late on a tip-in). true: the plan's need alone.
  bool soot_fuel_release_on_prediction = false;
  bool warm_start = true;
  // Up to 20 equality QPs of the active-set phase (the solver's default 5): 16 % of the WHTC bench's EMPC samples
  // needed 6-16 and paid 5 plus the interior point (docs, section 7). The airpath MPC keeps 5 (more cost it more).
  QpSettings qp = QpSettings{.max_active_set_solves = 20};

  void validate() const;  // throws ParameterError naming the parameter
};

// The per-channel poles of the airpath lag the EMPC predicts the emissions' inputs with
// (EmpcParameters::predict_airpath_lag): the diagonal of A_air^r, r = Ts_empc / Ts_air (airpath_steps_per_sample),
// clamped to [0, 0.999]. The identification's WHTC validation drives the LPV emissions model with the same lag.
Eigen::Vector2d predicted_airpath_lag(const AirpathLpvModel& air, int airpath_steps);
int airpath_steps_per_sample(const LpvTable& table);  // Ts_empc / Ts_air, at least 1
// Throws ParameterError when the EMPC cannot use the table: a log NOx state (the NOx price is linear in NOx).
// A log soot state is supported (the soot rows in log space, docs/hierarchicalmpc.md section 3).
void check_empc_table(const LpvTable& table);

struct EmpcInput {
  double N_e_rpm = 0;          // ρ₁
  double w_inj_trg_mg = 0;     // ρ₂ and the fuel demand
  double p_im_trg_kPa = 0;     // look-up target
  double chi_egr_trg_pct = 0;  // look-up target
  double NOx_ppm = 0;          // measured x_k
  double soot_pct = 0;
  // Plant positions minus the model's, measured by the airpath MPC (AirpathOutput::reach_bias); added
  // to the model-based reach rows.
  Eigen::Vector2d actuator_bias_pct = Eigen::Vector2d::Zero();
  // Measured p_im and chi_egr, the start of the predicted airpath lag (EmpcParameters::predict_airpath_lag);
  // NaN: taken as the last applied adjusted targets (no lag to predict).
  double p_im_kPa = std::numeric_limits<double>::quiet_NaN();
  double chi_egr_pct = std::numeric_limits<double>::quiet_NaN();
};

struct EmpcOutput {
  double p_im_adj_kPa = 0;
  double chi_egr_adj_pct = 0;
  double w_inj_adj_mg = 0;
  QpStatus status = QpStatus::Optimal;
  int iterations = 0;
  double solve_time_s = 0;
  double soot_slack_pct = 0;  // max_j ε_j of the solution
  bool fallback = false;      // the look-up targets were applied because the QP failed or input was invalid
  const char* message = "";   // why, when fallback (points into the EMPC object or a literal)
};

class Empc {
 public:
  explicit Empc(EmpcParameters parameters);

  // One EMPC sample at ρ_k from the given table. Never throws for bad measurements: falls back. Throws
  // ParameterError for a table the EMPC cannot use (check_empc_table), as build does.
  EmpcOutput step(const LpvTable& table, const EmpcInput& in);
  // Builds the QP for this input without solving it or changing the memory (tests, benchmarks).
  const QpProblem& build(const LpvTable& table, const EmpcInput& in);

  void reset();  // forget the rate memory (next step initialises from the look-up targets)
  const EmpcParameters& parameters() const { return p_; }
  const QpProblem& problem() const { return qp_; }
  const QpSolver& solver() const { return solver_; }

  // Predictions of the last successful solve, physical units (a log soot state mapped back): rows j = 1..N of (NOx, soot) and rows
  // j = 0..N−1 of (p_im, chi_egr, w_inj); slack ε_j for j = 1..N.
  const Eigen::MatrixXd& predicted_states() const { return X_pred_; }
  const Eigen::MatrixXd& planned_inputs() const { return U_plan_; }
  const Eigen::VectorXd& planned_slack() const { return eps_plan_; }

  // Memory of the rate-based formulation, flat (for FMU state save/restore).
  int state_size() const;
  void save_state(double* out) const;
  void restore_state(const double* in);

  int num_variables() const { return 4 * p_.horizon; }

 private:
  void condense(const EmissionsLpvModel& m, const AirpathLpvModel& air, const EmpcInput& in, int airpath_steps);
  void prepare_warm_start();
  void extract(const EmissionsLpvModel& m, const EmpcInput& in);

  EmpcParameters p_;
  QpProblem qp_;
  QpSolver solver_;
  // Memory: x_{k−1} (NOx, soot measured, in the table's state coordinates), u_{k−1} (applied adjusted targets), initialised flag,
  // warm-start point (z, λ, μ) of the last solve.
  bool initialised_ = false;
  Eigen::Vector2d x_prev_ = Eigen::Vector2d::Zero();
  Eigen::Vector3d u_prev_ = Eigen::Vector3d::Zero();
  bool have_warm_ = false;
  Eigen::VectorXd warm_z_, warm_lambda_, warm_mu_;
  // Workspace of the condensation.
  std::vector<Eigen::Matrix2d> Qsum_;            // Q_m = Σ_{q=0}^{m} Ãᵠ, m = 0..N_p
  std::vector<Eigen::Matrix<double, 2, 3>> QB_;  // D_x Q_m B̃, m = 0..N_p−1
  // Effect of Δũ_l on x_j, G_[(j−1)·N + l] (j = 1..N, l < j): Σ_{i=l}^{j−1} QB_{j−1−i} W_{i−l}, W_d the lag
  // weights (diag((1−a_p)a_pᵈ, (1−a_χ)a_χᵈ, [d = 0])); without the lag G = QB_{j−1−l}. x_free_: the free
  // response of x_j (measured Δx₀ and the lag's own approach to the last targets).
  std::vector<Eigen::Matrix<double, 2, 3>> G_;
  std::vector<Eigen::RowVector3d> nox_effect_sum_;  // Σ_{k'≤k} [G_{l+k',l}]_NOx, k = 0..N_p: the NOx price of Δũ_l
  std::vector<Eigen::Vector3d> lag_weight_;  // W_d's diagonal, d = 0..N_p−1
  std::vector<Eigen::Vector2d> x_free_;
  Eigen::MatrixXd X_pred_, U_plan_;
  Eigen::VectorXd eps_plan_, empty_;
  Eigen::Vector2d dx0_ = Eigen::Vector2d::Zero();
  // The model's one-step prediction of x_k made at k−1 (free_response_from_model; state coordinates); valid after
  // a solve.
  bool have_model_next_ = false;
  Eigen::Vector2d x_model_next_ = Eigen::Vector2d::Zero();
  // The LPV soot model's one-step RMS residual at ρ_k in the soot state's units (% opacity, or log units for a
  // log soot state; soot_margin_rms).
  double soot_rms_state_ = 0;
  // The soot rows' tightening below soot_max in the state: soot_margin_rms × soot_rms_state_.
  double soot_margin_state() const { return p_.soot_margin_rms > 0 ? p_.soot_margin_rms * soot_rms_state_ : 0.0; }
  double tightened_soot_limit_pct_ = 0;  // soot_max less the margin, % opacity (set by condense)
};

}  // namespace dieselmpc::hierarchicalmpc
