#pragma once
// Airpath tracking MPC (paper Sec. 3.2, after Zhang et al. 2022): a feedforward MPC that plans the
// actuator trajectory on the airpath LPV model (positional, "closes the loop around the model"), plus a
// rate-based feedback MPC on the deviation of the plant from that model, which gives integral action and
// offset-free tracking. Actuators v = (u_egr [%], u_vgt [% open, 100 = fully open]); the paper writes the
// VGT in % closed (= 100 − u_vgt). Formulation: docs/hierarchicalmpc.md.
#include <Eigen/Dense>

#include "empc/empc.hpp"  // ParameterError
#include "dieselmpc/lpv/lpv_table.hpp"
#include "qp/qp_solver.hpp"

namespace dieselmpc::hierarchicalmpc {

struct ActuatorLimits {
  double egr_min_pct = 0.0, egr_max_pct = 100.0;
  double vgt_min_pct = 20.0, vgt_max_pct = 100.0;  // % open; the paper's 0–80 % closed
  double egr_rate_pct_per_s = 200.0;  // full stroke in 0.5 s
  double vgt_rate_pct_per_s = 160.0;  // 20→100 % in 0.5 s
  Eigen::Vector2d min() const { return {egr_min_pct, vgt_min_pct}; }
  Eigen::Vector2d max() const { return {egr_max_pct, vgt_max_pct}; }
  Eigen::Vector2d rate() const { return {egr_rate_pct_per_s, vgt_rate_pct_per_s}; }
};

struct AirpathMpcParameters {
  int horizon = 10;             // N (0.5 s at 50 ms)
  double sample_time_s = 0.05;  // must equal the airpath LPV sample time
  // Weights, physical units: Q on (p_im [kPa], chi_egr [%]) errors, R on actuator moves [%], S on the
  // distance of the FF plan from the model's steady-state input for the target (regularises the plan).
  Eigen::Vector2d Q_ff = Eigen::Vector2d(0.04, 1.0);  // 5 kPa ≙ 1 % EGR rate
  Eigen::Vector2d R_ff = Eigen::Vector2d(2e-3, 2e-3);
  Eigen::Vector2d S_ff = Eigen::Vector2d(1e-4, 1e-4);
  // FB: 1 % EGR rate ≙ 2.2 kPa, five times less weight on chi_egr than the FF: the chi_egr response to
  // the VGT (0.1–0.2 s) is as fast as the actuators' delays and lags, which the model does not have.
  Eigen::Vector2d Q_fb = Eigen::Vector2d(0.04, 0.2);
  Eigen::Vector2d R_fb = Eigen::Vector2d(1e-3, 1e-3);
  // FB move penalty on the settled output change a move causes, G_dc·Δδv [1/kPa², 1/%²]. The airpath is
  // ill-conditioned (EGR valve weak, VGT moving p_im and chi_egr together): a penalty on the moves alone
  // lets the integral action crawl along the weak direction; one on their effect makes it equally fast
  // in every output direction.
  // 50·Q_fb: the integral action removes an offset with a time constant of about 1 s.
  Eigen::Vector2d R_fb_output = Eigen::Vector2d(2.0, 10.0);
  // Terminal cost on the model's settled output (the horizon's tail held forever), as this many stage
  // weights Q: the 0.5 s horizon is shorter than the p_im time constant (1–5 s on the identified engine),
  // so without it the FB integrates along the short-horizon response, not the steady-state gain.
  double terminal_weight_ff = 10.0;
  double terminal_weight_fb = 10.0;
  ActuatorLimits limits;
  // The FF plan keeps this far inside the limits (authority left to the FB); the EMPC's targets must be
  // reachable within the same range.
  double ff_margin_pct = 2.0;
  // Low-pass time constant of the measured reach bias (below): long against the airpath transients, so
  // the bias is the steady-state model error, not the lag of the plant behind its commands.
  double reach_bias_time_constant_s = 1.0;
  bool feedback_enabled = true;
  bool warm_start = true;
  QpSettings qp;

  void validate() const;
};

struct AirpathInput {
  double N_e_rpm = 0;
  double w_inj_mg = 0;          // the fuel actually injected (w_inj_adj)
  double p_im_ref_kPa = 0;      // adjusted targets from the EMPC (or the look-up targets)
  double chi_egr_ref_pct = 0;
  double p_im_kPa = 0;          // measured
  double chi_egr_pct = 0;
};

struct AirpathOutput {
  double u_egr_pct = 0, u_vgt_pct = 0;
  Eigen::Vector2d v_ff = Eigen::Vector2d::Zero();  // feedforward part
  Eigen::Vector2d v_fb = Eigen::Vector2d::Zero();  // feedback part (v = v_ff + v_fb)
  // Where the FF model settles with the FF plan's last input, minus the target: non-zero when the target
  // is outside what the FF may command in its model; the FB then removes it on the plant.
  Eigen::Vector2d ff_shortfall = Eigen::Vector2d::Zero();
  bool at_limit = false;  // an applied actuator position sits at its limit: the target may be unreachable
  // Reach bias: applied positions minus the positions at which the model settles at the measured output,
  // low-passed. The EMPC adds it to its model-based reach rows, so its targets stay reachable on the plant.
  Eigen::Vector2d reach_bias = Eigen::Vector2d::Zero();
  QpStatus ff_status = QpStatus::Optimal, fb_status = QpStatus::Optimal;
  int ff_iterations = 0, fb_iterations = 0;
  double solve_time_s = 0;
  bool ff_fallback = false, fb_fallback = false;
  const char* message = "";  // why, when a fallback was taken
};

class AirpathMpc {
 public:
  explicit AirpathMpc(AirpathMpcParameters parameters);

  AirpathOutput step(const LpvTable& table, const AirpathInput& in);
  void reset();
  // Actuator positions the controller starts from (otherwise the model's steady-state input).
  void set_initial_actuators(double u_egr_pct, double u_vgt_pct);

  const AirpathMpcParameters& parameters() const { return p_; }
  const QpProblem& ff_problem() const { return ff_qp_; }
  const QpProblem& fb_problem() const { return fb_qp_; }
  const QpSolver& ff_solver() const { return ff_solver_; }
  const QpSolver& fb_solver() const { return fb_solver_; }
  const Eigen::MatrixXd& ff_plan() const { return ff_plan_; }   // N × 2 planned v_ff
  const Eigen::Vector2d& model_state() const { return z_hat_; }  // FF model's p_im, chi_egr

  int state_size() const;
  void save_state(double* out) const;
  void restore_state(const double* in);

 private:
  bool run_ff(const AirpathLpvModel& m, const AirpathInput& in);
  bool run_fb(const AirpathLpvModel& m, const Eigen::Vector2d& dz, const Eigen::Vector2d& dz0,
              const Eigen::Vector2d& shortfall);
  // DC gain (I − A)⁻¹B and fuel gain of the model; false when A is too close to an integrator for one.
  bool settled_gains(const AirpathLpvModel& m);
  // Shifts a vector of N two-element blocks one block earlier; the last block is kept or zeroed.
  static void shift_blocks(Eigen::VectorXd& v, bool keep_last);

  AirpathMpcParameters p_;
  QpProblem ff_qp_, fb_qp_;
  QpSolver ff_solver_, fb_solver_;
  // Memory.
  bool initialised_ = false;
  bool have_initial_v_ = false;
  Eigen::Vector2d initial_v_ = Eigen::Vector2d::Zero();
  Eigen::Vector2d z_hat_ = Eigen::Vector2d::Zero();      // FF model state at the current sample
  Eigen::Vector2d v_ff_prev_ = Eigen::Vector2d::Zero();  // last FF command
  Eigen::Vector2d v_prev_ = Eigen::Vector2d::Zero();     // last applied command
  Eigen::Vector2d dz_prev_ = Eigen::Vector2d::Zero();    // last deviation z − ẑ
  bool ff_warm_ = false, fb_warm_ = false;
  Eigen::VectorXd ff_z_, ff_lambda_, ff_mu_, fb_z_, fb_lambda_, fb_mu_;
  // Workspace.
  Eigen::MatrixXd Gamma_, ff_plan_, tmp_;
  Eigen::VectorXd c_, r_, Qbar_, Rbar_, vref_, empty_;
  std::vector<Eigen::Matrix2d> Apow_, Qsum_;
  Eigen::Matrix2d G_dc_ = Eigen::Matrix2d::Zero(), tail_ = Eigen::Matrix2d::Zero();  // (I−A)⁻¹B, A(I−A)⁻¹
  Eigen::Vector2d G_f_dc_ = Eigen::Vector2d::Zero();                                // (I−A)⁻¹B_f
  Eigen::Vector2d ff_shortfall_ = Eigen::Vector2d::Zero();
  Eigen::Vector2d reach_bias_ = Eigen::Vector2d::Zero();
  bool have_dc_ = false;
};

}  // namespace dieselmpc::hierarchicalmpc
