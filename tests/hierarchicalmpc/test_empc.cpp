// EMPC: closed form without active constraints, predictions against the paper's extended-state model,
// offset removal by the rate-based form, soft soot limit, closed-loop constraint satisfaction.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <string>

#include "dieselmpc/hierarchicalmpc/empc.hpp"
#include "dieselmpc/hierarchicalmpc/reference/qp_reference.hpp"
#include "dieselmpc/hierarchicalmpc/reference/synthetic_lpv.hpp"

namespace dieselmpc::hierarchicalmpc {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// The paper's extended-state model, x_ext = (Δx_j, x̃_{j−1}, ũ_{j−1}) (scaled: x̃ = (x − x_ss) / σ_x, ũ likewise),
// x_ext⁺ = A x_ext + B Δũ with the block matrices from the LPV model's A, B: written from the paper, independent of
// the condensing code; the test oracles below (simulate_paper, held_plan_cost) both propagate it.
struct PaperExtendedModel {
  using State = Eigen::Matrix<double, 7, 1>;
  const EmissionsLpvModel& m;
  Eigen::Matrix<double, 7, 7> A = Eigen::Matrix<double, 7, 7>::Zero();
  Eigen::Matrix<double, 7, 3> B = Eigen::Matrix<double, 7, 3>::Zero();
  explicit PaperExtendedModel(const EmissionsLpvModel& model) : m(model) {
    A.block<2, 2>(0, 0) = m.A;
    A.block<2, 2>(2, 0).setIdentity();
    A.block<2, 2>(2, 2).setIdentity();
    A.block<3, 3>(4, 4).setIdentity();
    B.block<2, 3>(0, 0) = m.B;
    B.block<3, 3>(4, 0).setIdentity();
  }
  // From the measured emissions x_k, the previous sample's x_{k−1} and the previous (physical) input.
  State state(const Eigen::Vector2d& x_k, const Eigen::Vector2d& x_prev, const Eigen::Vector3d& u_prev) const {
    State ext;
    ext.segment<2>(0) = (x_k - x_prev).cwiseQuotient(m.sigma_x);
    ext.segment<2>(2) = (x_prev - m.x_ss).cwiseQuotient(m.sigma_x);
    ext.segment<3>(4) = (u_prev - m.u_ss).cwiseQuotient(m.sigma_u);
    return ext;
  }
  // The physical emissions x_j = x_ss + σ_x (x̃_{j−1} + Δx_j) of a propagated state.
  Eigen::Vector2d emissions(const State& ext) const {
    return m.x_ss + m.sigma_x.cwiseProduct(ext.segment<2>(2) + ext.segment<2>(0));
  }
};

// The paper's extended state propagated and the stage cost summed over the horizon.
struct PaperSimulation {
  Eigen::MatrixXd X;  // N × 2 physical states x_1..x_N
  Eigen::MatrixXd U;  // N × 3 physical inputs u_0..u_{N−1}
  double cost = 0;
};
PaperSimulation simulate_paper(const EmissionsLpvModel& m, const EmpcParameters& p, const EmpcInput& in,
                               const Eigen::Vector2d& x_prev, const Eigen::Vector3d& u_prev,
                               const Eigen::VectorXd& z) {
  const int N = p.horizon;
  const PaperExtendedModel model(m);
  // The state at j = 0 is (Δx_0, x̃_{−1}, ũ_{−1}).
  PaperExtendedModel::State ext = model.state(Eigen::Vector2d(in.NOx_ppm, in.soot_pct), x_prev, u_prev);
  PaperSimulation s;
  s.X.resize(N, 2);
  s.U.resize(N, 3);
  for (int j = 0; j < N; ++j) {
    const Eigen::Vector3d du = z.segment<3>(3 * j);
    ext = model.A * ext + model.B * du;  // now (Δx_{j+1}, x̃_j, ũ_j)
    const Eigen::Vector3d u = m.u_ss + m.sigma_u.cwiseProduct(ext.segment<3>(4));
    const Eigen::Vector2d x = model.emissions(ext);
    s.X.row(j) = x.transpose();
    s.U.row(j) = u.transpose();
    const double eps = z[3 * N + j];
    s.cost += p.alpha * std::pow(in.p_im_trg_kPa - u[0], 2) + p.beta * std::pow(in.chi_egr_trg_pct - u[1], 2) +
              p.gamma * (in.w_inj_trg_mg - u[2]) + p.eta * x[0] + p.zeta * eps + du.dot(p.R.asDiagonal() * du);
  }
  return s;
}

EmpcParameters unconstrained_parameters() {
  EmpcParameters p;
  p.fuel_min_fraction = 1e-6;
  p.fuel_max_fraction = 1e6;
  p.p_im_band_kPa = p.chi_egr_band_pct = 1e6;
  p.p_im_min_kPa = p.chi_egr_min_pct = -1e6;
  p.p_im_max_kPa = p.chi_egr_max_pct = 1e6;
  p.soot_limit_enabled = false;
  p.reachability_enabled = false;
  return p;
}

EmpcInput operating_point() {
  EmpcInput in;
  in.N_e_rpm = 1500;
  in.w_inj_trg_mg = 60;
  in.p_im_trg_kPa = reference::synthetic_p_im_kPa(1500, 60);
  in.chi_egr_trg_pct = reference::synthetic_chi_egr_pct(1500, 60);
  in.NOx_ppm = 950;
  in.soot_pct = 3.0;
  return in;
}

TEST(Empc, UnconstrainedSolutionMatchesClosedFormOfThePaperModel) {
  const LpvTable t = reference::synthetic_table();
  EmpcParameters p = unconstrained_parameters();
  p.gamma = 0.05;
  Empc empc(p);
  EmpcInput in = operating_point();
  ASSERT_FALSE(empc.step(t, in).fallback);  // first sample: initialises the memory
  const Eigen::Vector2d x_prev(in.NOx_ppm, in.soot_pct);
  const EmpcOutput first = empc.step(t, in);  // second sample from a known memory
  const Eigen::Vector3d u_prev(first.p_im_adj_kPa, first.chi_egr_adj_pct, first.w_inj_adj_mg);
  in.NOx_ppm = 1010;  // the emissions moved since the last sample
  in.soot_pct = 2.7;
  const Eigen::Vector2d x_prev2 = Eigen::Vector2d(950, 3.0);
  (void)x_prev;
  const EmpcOutput out = empc.step(t, in);
  ASSERT_EQ(out.status, QpStatus::Optimal) << out.message;
  const EmissionsLpvModel m = t.emissions_at(in.N_e_rpm, in.w_inj_trg_mg);

  // Quadratic cost J(Δu) of the paper model, identified exactly from evaluations: J = c + gᵀz + ½ zᵀHz.
  const int N = p.horizon, nu = 3 * N;
  auto J = [&](const Eigen::VectorXd& du) {
    Eigen::VectorXd z = Eigen::VectorXd::Zero(4 * N);
    z.head(nu) = du;
    return simulate_paper(m, p, in, x_prev2, u_prev, z).cost;
  };
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(nu);
  const double J0 = J(zero);
  Eigen::VectorXd g(nu), Jp(nu), Jm(nu);
  for (int i = 0; i < nu; ++i) {
    Eigen::VectorXd e = zero;
    e[i] = 1.0;
    Jp[i] = J(e);
    Jm[i] = J(-e);
    g[i] = 0.5 * (Jp[i] - Jm[i]);
  }
  Eigen::MatrixXd H(nu, nu);
  for (int i = 0; i < nu; ++i)
    for (int k = 0; k < nu; ++k) {
      Eigen::VectorXd e = zero;
      e[i] += 1.0;
      e[k] += 1.0;
      H(i, k) = i == k ? Jp[i] + Jm[i] - 2 * J0 : J(e) - Jp[i] - Jp[k] + J0;
    }
  const Eigen::VectorXd du_star = H.ldlt().solve(-g);
  const Eigen::VectorXd du = empc.solver().x().head(nu);
  EXPECT_LT((du - du_star).lpNorm<Eigen::Infinity>(), 1e-6 * std::max(1.0, du_star.lpNorm<Eigen::Infinity>()))
      << "EMPC " << du.head(6).transpose() << "\nclosed form " << du_star.head(6).transpose();
  EXPECT_LT(empc.planned_slack().maxCoeff(), 1e-6);
  // The EMPC's predictions are the paper model's trajectories under its plan.
  Eigen::VectorXd z = empc.solver().x();
  const PaperSimulation s = simulate_paper(m, p, in, x_prev2, u_prev, z);
  EXPECT_LT((s.X - empc.predicted_states()).cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_LT((s.U - empc.planned_inputs()).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_NEAR(out.p_im_adj_kPa, s.U(0, 0), 1e-9);
  EXPECT_NEAR(out.w_inj_adj_mg, s.U(0, 2), 1e-9);
  // And the QP's objective is that cost (up to its constant).
  EXPECT_NEAR(empc.solver().result().objective + J0, s.cost, 1e-6 * std::abs(s.cost));
}

TEST(Empc, QpMeetsKktIndependently) {
  const LpvTable t = reference::synthetic_table();
  EmpcParameters p;
  p.reachability_enabled = false;  // NLopt SLSQP returns no solution with the 20 reach rows on (measured)
  p.soot_limit_enabled = true;
  p.soot_max_pct = 2.5;
  Empc empc(p);
  const EmpcInput in = operating_point();
  ASSERT_FALSE(empc.step(t, in).fallback);
  const auto k = reference::check_kkt(empc.problem(), empc.solver().x(), empc.solver().y(), empc.solver().lambda(),
                                 empc.solver().mu());
  EXPECT_LT(k.stationarity, 1e-6);
  EXPECT_LT(k.primal, 1e-6);
  EXPECT_LT(k.dual_sign, 1e-9);
  EXPECT_LT(k.complementarity, 1e-6);
  EXPECT_EQ(empc.num_variables(), 40);
  // A second solver on the same QP: SLSQP cannot find a lower objective, and lands on the same plan.
  const auto ref = reference::nlopt_qp(empc.problem(), Eigen::VectorXd::Zero(40));
  ASSERT_TRUE(ref.has_value());
  const double obj = empc.solver().result().objective;
  EXPECT_GE(empc.problem().objective(*ref), obj - 1e-6 * std::max(1.0, std::abs(obj)));
  EXPECT_LT((*ref - empc.solver().x()).lpNorm<Eigen::Infinity>(), 1e-3);
}

TEST(Empc, RateBasedPredictionRemovesAConstantModelOffset) {
  // The true plant is the LPV model plus a constant additive error c in x̃ each step. The rate-based
  // prediction (Δx) is exact for it; the positional prediction of the same model is not.
  const LpvTable t = reference::synthetic_table();
  EmpcParameters p;
  Empc empc(p);
  EmpcInput in = operating_point();
  const EmissionsLpvModel m = t.emissions_at(in.N_e_rpm, in.w_inj_trg_mg);
  const Eigen::Vector2d c(0.4, -0.3);  // normalised offset: 60+ ppm NOx, 0.3 % soot per step
  auto plant = [&](const Eigen::Vector2d& x, const Eigen::Vector3d& u) {
    const Eigen::Vector2d xt = (x - m.x_ss).cwiseQuotient(m.sigma_x);
    const Eigen::Vector3d ut = (u - m.u_ss).cwiseQuotient(m.sigma_u);
    return Eigen::Vector2d(m.x_ss + m.sigma_x.cwiseProduct(m.A * xt + m.B * ut + c));
  };
  // Drive the plant with the EMPC for a few samples so that its memory holds real x_{k−1}, u_{k−1}.
  Eigen::Vector2d x(900, 2.0);
  Eigen::Vector3d u(in.p_im_trg_kPa, in.chi_egr_trg_pct, in.w_inj_trg_mg);
  for (int k = 0; k < 30; ++k) x = plant(x, u);
  for (int k = 0; k < 5; ++k) {
    in.NOx_ppm = x[0];
    in.soot_pct = x[1];
    const EmpcOutput o = empc.step(t, in);
    ASSERT_EQ(o.status, QpStatus::Optimal) << o.message;
    u << o.p_im_adj_kPa, o.chi_egr_adj_pct, o.w_inj_adj_mg;
    x = plant(x, u);
  }
  in.NOx_ppm = x[0];
  in.soot_pct = x[1];
  ASSERT_EQ(empc.step(t, in).status, QpStatus::Optimal);
  // Simulate the true plant under the plan.
  Eigen::Vector2d xs = x, xpos = x;
  double err_rate = 0, err_pos = 0;
  for (int j = 0; j < p.horizon; ++j) {
    const Eigen::Vector3d uj = empc.planned_inputs().row(j).transpose();
    xs = plant(xs, uj);
    // Positional prediction with the nominal model (no c): what a non-rate-based MPC would predict.
    const Eigen::Vector2d xt = (xpos - m.x_ss).cwiseQuotient(m.sigma_x);
    const Eigen::Vector3d ut = (uj - m.u_ss).cwiseQuotient(m.sigma_u);
    xpos = m.x_ss + m.sigma_x.cwiseProduct(m.A * xt + m.B * ut);
    const Eigen::Vector2d pred = empc.predicted_states().row(j).transpose();
    err_rate = std::max(err_rate, ((pred - xs).cwiseQuotient(m.sigma_x)).cwiseAbs().maxCoeff());
    err_pos = std::max(err_pos, ((xpos - xs).cwiseQuotient(m.sigma_x)).cwiseAbs().maxCoeff());
  }
  EXPECT_LT(err_rate, 1e-9);
  EXPECT_GT(err_pos, 0.1);  // the positional model misses the offset by a visible amount
}

TEST(Empc, SootLimitHoldsInThePredictionUpToTheSlack) {
  const LpvTable t = reference::synthetic_table();
  EmpcInput in = operating_point();
  in.soot_pct = 4.0;  // above the limit now: the slack must absorb what cannot be removed at once
  EmpcParameters p;
  p.eta = 5e-3;  // NOx penalty pushes towards more EGR, hence more soot
  Empc free_empc(p);
  p.soot_limit_enabled = true;
  p.soot_max_pct = 3.0;
  p.zeta = 50.0;
  Empc limited(p);
  ASSERT_EQ(free_empc.step(t, in).status, QpStatus::Optimal);
  const EmpcOutput o = limited.step(t, in);
  ASSERT_EQ(o.status, QpStatus::Optimal) << o.message;
  const auto& X = limited.predicted_states();
  const auto& eps = limited.planned_slack();
  for (int j = 0; j < p.horizon; ++j) {
    EXPECT_LE(X(j, 1), p.soot_max_pct + eps[j] + 1e-6) << "j = " << j + 1;
    EXPECT_GE(eps[j], -1e-9);
    // The slack is the smallest that works: never more than the excess.
    EXPECT_LE(eps[j], std::max(0.0, X(j, 1) - p.soot_max_pct) + 1e-5);
  }
  EXPECT_NEAR(o.soot_slack_pct, eps.maxCoeff(), 1e-12);
  // The limit changes the plan: predicted soot at the end of the horizon lower than without it.
  EXPECT_LT(X(p.horizon - 1, 1), free_empc.predicted_states()(p.horizon - 1, 1) - 1e-3);
  // Without the limit the prediction exceeds it.
  EXPECT_GT(free_empc.predicted_states().col(1).maxCoeff(), p.soot_max_pct);
}

// The synthetic table with a log soot state, log(soot + s₀): x_ss and σ mapped to the state's coordinates
// (σ by the slope at x_ss), the normalised dynamics kept.
constexpr double kSootLogOffset_pct = 1.0;
LpvTable log_soot_synthetic_table() {
  LpvTable t = reference::synthetic_table();
  for (int i = 0; i < t.num_speeds(); ++i)
    for (int j = 0; j < t.num_fuels(); ++j) {
      EmissionsLpvModel& e = t.point(i, j).emissions;
      const double s_ss = e.x_ss[1];
      e.state.log_offset = Eigen::Vector2d(0, kSootLogOffset_pct);
      e.x_ss[1] = std::log(s_ss + kSootLogOffset_pct);
      e.sigma_x[1] /= s_ss + kSootLogOffset_pct;
    }
  return t;
}

TEST(Empc, LogSootPredictionMatchesADirectEvaluation) {
  // The EMPC's predicted soot with a log state against the paper's extended-state model run in the state's
  // coordinates (simulate_paper, independent of the condensing) and mapped back, exp(ℓ) − s₀.
  const LpvTable t = log_soot_synthetic_table();
  EmpcParameters p = unconstrained_parameters();
  p.eta = 5e-3;
  Empc empc(p);
  EmpcInput in = operating_point();
  ASSERT_FALSE(empc.step(t, in).fallback);
  const EmpcOutput first = empc.step(t, in);
  const Eigen::Vector3d u_prev(first.p_im_adj_kPa, first.chi_egr_adj_pct, first.w_inj_adj_mg);
  const Eigen::Vector2d x_prev(in.NOx_ppm, in.soot_pct);
  in.NOx_ppm = 1010;
  in.soot_pct = 2.2;
  ASSERT_EQ(empc.step(t, in).status, QpStatus::Optimal);
  const EmissionsLpvModel m = t.emissions_at(in.N_e_rpm, in.w_inj_trg_mg);
  EmpcInput in_state = in;
  in_state.soot_pct = std::log(in.soot_pct + kSootLogOffset_pct);
  const Eigen::Vector2d x_prev_state(x_prev[0], std::log(x_prev[1] + kSootLogOffset_pct));
  const PaperSimulation s = simulate_paper(m, p, in_state, x_prev_state, u_prev, empc.solver().x());
  for (int j = 0; j < p.horizon; ++j) {
    EXPECT_NEAR(empc.predicted_states()(j, 0), s.X(j, 0), 1e-8) << "NOx, j = " << j + 1;
    const double soot_direct = std::exp(s.X(j, 1)) - kSootLogOffset_pct;
    EXPECT_NEAR(empc.predicted_states()(j, 1), soot_direct, 1e-10 * std::max(1.0, soot_direct)) << "soot, j = " << j + 1;
  }
  // The same table in linear coordinates predicts a different soot (the map is in use, not ignored).
  Empc linear(p);
  const LpvTable lin = reference::synthetic_table();
  EmpcInput in0 = operating_point();
  ASSERT_FALSE(linear.step(lin, in0).fallback);
  linear.step(lin, in0);
  linear.step(lin, in);
  EXPECT_GT((linear.predicted_states().col(1) - empc.predicted_states().col(1)).cwiseAbs().maxCoeff(), 1e-3);
}

// A format-3 table's output terms (the soot λ term and the NOx EGR term) leave the EMPC's QP the format-2 table's, bit
// for bit: the EMPC reads λ̂ and the EGR rate at the measurement and holds them over the horizon, and held output terms
// drop out of the velocity-form rows. At this input both terms are far from zero (the airpath behind its target), so
// an EMPC that put them into its prediction (session 10's along-plan option, measured worse and removed) fails here;
// so does one whose free response read them. With and without the predicted airpath lag (which reads the measured
// airpath), the built QP and three solved samples.
TEST(Empc, Format3TermsLeaveTheQpTheFormat2Tables) {
  LpvTable t = reference::synthetic_table();
  auto curve = std::make_shared<SootLambdaCurve>();
  curve->lambda = {1.0, 1.3, 1.6, 2.0, 3.0};
  curve->soot_pct = {50, 30, 10, 4, 1};
  t.soot_lambda = curve;
  auto nox = std::make_shared<SootLambdaCurve>();
  nox->lambda = {-20, 0, 5};
  nox->soot_pct = {3, 1, 0.9};
  t.nox_egr = nox;
  for (int i = 0; i < t.num_speeds(); ++i)
    for (int j = 0; j < t.num_fuels(); ++j) t.point(i, j).emissions.lambda_ss = 1.45;
  t.validate();
  const LpvTable plain = reference::synthetic_table();
  EmpcInput in = operating_point();
  in.p_im_kPa = in.p_im_trg_kPa - 12;  // λ̂ inside the curve's steep [1.3, 1.6] segment
  in.chi_egr_pct = in.chi_egr_trg_pct - 3;
  const EmissionsLpvModel m = t.emissions_at(in.N_e_rpm, in.w_inj_trg_mg);
  ASSERT_TRUE(m.has_lambda_term());
  const Eigen::Vector3d z_meas(in.p_im_kPa, in.chi_egr_pct, in.w_inj_trg_mg);
  EXPECT_GT(std::abs(soot_lambda_term(m, z_meas)), 1.0);  // % soot
  EXPECT_GT(std::abs(nox_egr_term(m, z_meas)), 10.0);     // ppm
  auto expect_same_qp = [](const QpProblem& a, const QpProblem& b) {
    EXPECT_EQ(a.H, b.H);
    EXPECT_EQ(a.f, b.f);
    EXPECT_EQ(a.Aeq, b.Aeq);
    EXPECT_EQ(a.beq, b.beq);
    EXPECT_EQ(a.A, b.A);
    EXPECT_EQ(a.lb, b.lb);
    EXPECT_EQ(a.ub, b.ub);
    EXPECT_EQ(a.xlb, b.xlb);
    EXPECT_EQ(a.xub, b.xub);
  };
  for (const bool lag : {false, true}) {
    SCOPED_TRACE(lag ? "with the airpath lag" : "without the airpath lag");
    EmpcParameters p = unconstrained_parameters();
    p.predict_airpath_lag = lag;
    p.free_response_from_model = lag;  // the model's own increment (x_model_next_) as well, in one of the two
    p.soot_limit_enabled = true;
    p.soot_max_pct = 2.5;  // below the measured 3 %: the soot rows bind
    Empc a(p), b(p);
    expect_same_qp(a.build(t, in), b.build(plain, in));
    EmpcInput step_in = in;
    for (int k = 0; k < 3; ++k) {
      const EmpcOutput oa = a.step(t, step_in), ob = b.step(plain, step_in);
      ASSERT_FALSE(oa.fallback) << oa.message;
      expect_same_qp(a.problem(), b.problem());
      EXPECT_EQ(oa.p_im_adj_kPa, ob.p_im_adj_kPa);
      EXPECT_EQ(oa.chi_egr_adj_pct, ob.chi_egr_adj_pct);
      EXPECT_EQ(oa.w_inj_adj_mg, ob.w_inj_adj_mg);
      EXPECT_EQ(a.predicted_states(), b.predicted_states());
      step_in.NOx_ppm += 20;
      step_in.soot_pct -= 0.1;
      step_in.p_im_kPa += 3;
    }
  }
}

TEST(Empc, LogSootLimitIsTheLinearRowInLogSpace) {
  // soot_j ≤ soot_max as log(soot_j + s₀) ≤ log(soot_max + s₀), scaled by (soot_max + s₀): the predicted soot is
  // at or below the limit where no slack is used, and the slack is the row's excess in % at the limit.
  const LpvTable t = log_soot_synthetic_table();
  EmpcInput in = operating_point();
  in.soot_pct = 4.0;
  EmpcParameters p;
  p.eta = 5e-3;
  p.soot_limit_enabled = true;
  p.soot_max_pct = 3.0;
  p.zeta = 50.0;
  Empc limited(p);
  Empc free_empc([&] { EmpcParameters q = p; q.soot_limit_enabled = false; return q; }());
  ASSERT_EQ(free_empc.step(t, in).status, QpStatus::Optimal);
  const EmpcOutput o = limited.step(t, in);
  ASSERT_EQ(o.status, QpStatus::Optimal) << o.message;
  const auto& X = limited.predicted_states();
  const auto& eps = limited.planned_slack();
  const double c = p.soot_max_pct + kSootLogOffset_pct;
  int binding = 0;
  for (int j = 0; j < p.horizon; ++j) {
    const double row = c * (std::log(X(j, 1) + kSootLogOffset_pct) - std::log(c));
    EXPECT_LE(row, eps[j] + 1e-6) << "j = " << j + 1;
    EXPECT_LE(eps[j], std::max(0.0, row) + 1e-5) << "the slack is the smallest that works, j = " << j + 1;
    if (eps[j] < 1e-7) {
      EXPECT_LE(X(j, 1), p.soot_max_pct + 1e-6) << "j = " << j + 1;
    }
    binding += row > -1e-4;
  }
  EXPECT_GT(binding, 0) << "the limit binds somewhere";
  EXPECT_GT(free_empc.predicted_states().col(1).maxCoeff(), p.soot_max_pct);
  EXPECT_LT(X(p.horizon - 1, 1), free_empc.predicted_states()(p.horizon - 1, 1) - 1e-3);
}

TEST(Empc, LogNoxTableIsRefused) {
  LpvTable t = reference::synthetic_table();
  for (int i = 0; i < t.num_speeds(); ++i)
    for (int j = 0; j < t.num_fuels(); ++j) t.point(i, j).emissions.state.log_offset[0] = 10.0;
  try {
    check_empc_table(t);
    FAIL() << "no error";
  } catch (const ParameterError& e) {
    EXPECT_NE(std::string(e.what()).find("NOx state is log"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW(check_empc_table(log_soot_synthetic_table()));
}

// A direct Empc user (no HierarchicalController in front) is refused the log-NOx table too, by step and build,
// and the refused step leaves the EMPC uninitialised: the next step on a usable table starts from its input.
TEST(Empc, DirectUserIsRefusedALogNoxTable) {
  LpvTable log_nox = reference::synthetic_table();
  for (int i = 0; i < log_nox.num_speeds(); ++i)
    for (int j = 0; j < log_nox.num_fuels(); ++j) log_nox.point(i, j).emissions.state.log_offset[0] = 10.0;
  const EmpcInput in = operating_point();
  Empc e{EmpcParameters{}};
  try {
    e.step(log_nox, in);
    FAIL() << "step: no error";
  } catch (const ParameterError& err) {
    EXPECT_NE(std::string(err.what()).find("NOx state is log"), std::string::npos) << err.what();
  }
  EXPECT_THROW(e.build(log_nox, in), ParameterError);
  Empc fresh{EmpcParameters{}};
  const EmpcOutput a = e.step(reference::synthetic_table(), in);
  const EmpcOutput b = fresh.step(reference::synthetic_table(), in);
  ASSERT_EQ(a.status, QpStatus::Optimal) << a.message;
  EXPECT_EQ(a.p_im_adj_kPa, b.p_im_adj_kPa);
  EXPECT_EQ(a.chi_egr_adj_pct, b.chi_egr_adj_pct);
  EXPECT_EQ(a.w_inj_adj_mg, b.w_inj_adj_mg);
}

TEST(Empc, HigherNoxPenaltyLowersPredictedNox) {
  const LpvTable t = reference::synthetic_table();
  const EmpcInput in = operating_point();
  double previous = kInf;
  for (double eta : {0.0, 1e-3, 5e-3, 2e-2}) {
    EmpcParameters p;
    p.eta = eta;
    Empc e(p);
    ASSERT_EQ(e.step(t, in).status, QpStatus::Optimal);
    const double nox = e.predicted_states().col(0).sum();
    EXPECT_LT(nox, previous) << "eta " << eta;
    previous = nox;
  }
}

TEST(Empc, ConstraintsMetInClosedLoopOnAnLpvPlant) {
  const LpvTable t = reference::synthetic_table();
  EmpcParameters p;
  p.soot_limit_enabled = true;
  p.soot_max_pct = 3.0;
  p.eta = 5e-3;
  Empc empc(p);
  reference::EmissionsPlant plant{&t, 1.15, Eigen::Vector2d(5.0, 0.01)};  // gain and offset mismatch
  plant.x << 800, 2.0;
  int fallbacks = 0, soot_active = 0, fuel_cut = 0;
  double max_excess = 0;
  for (int k = 0; k < 200; ++k) {
    const double time = 0.1 * k;
    EmpcInput in;
    in.N_e_rpm = 1200 + 400 * std::sin(0.3 * time);
    in.w_inj_trg_mg = k < 50 ? 40 : k < 120 ? 95 : 55;  // tip-in, tip-out
    in.p_im_trg_kPa = reference::synthetic_p_im_kPa(in.N_e_rpm, in.w_inj_trg_mg);
    in.chi_egr_trg_pct = reference::synthetic_chi_egr_pct(in.N_e_rpm, in.w_inj_trg_mg);
    in.NOx_ppm = plant.x[0];
    in.soot_pct = plant.x[1];
    const EmpcOutput o = empc.step(t, in);
    fallbacks += o.fallback;
    EXPECT_GE(o.w_inj_adj_mg, 0.9 * in.w_inj_trg_mg - 1e-6) << "k " << k;
    EXPECT_LE(o.w_inj_adj_mg, in.w_inj_trg_mg + 1e-6) << "k " << k;
    EXPECT_LE(std::abs(o.p_im_adj_kPa - in.p_im_trg_kPa), p.p_im_band_kPa + 1e-6);
    EXPECT_LE(std::abs(o.chi_egr_adj_pct - in.chi_egr_trg_pct), p.chi_egr_band_pct + 1e-6);
    EXPECT_GE(o.chi_egr_adj_pct, p.chi_egr_min_pct - 1e-6);
    // Predicted soot within limit + slack at every sample.
    bool active = false;
    for (int j = 0; j < p.horizon; ++j) {
      const double margin = empc.predicted_states()(j, 1) - p.soot_max_pct - empc.planned_slack()[j];
      max_excess = std::max(max_excess, margin);
      active = active || margin > -1e-4;
    }
    soot_active += active;
    fuel_cut += o.w_inj_adj_mg < in.w_inj_trg_mg - 0.1;
    plant.step(in.N_e_rpm, Eigen::Vector3d(o.p_im_adj_kPa, o.chi_egr_adj_pct, o.w_inj_adj_mg));
  }
  EXPECT_EQ(fallbacks, 0);
  EXPECT_LT(max_excess, 1e-6);
  // The run exercises the constraints it checks.
  EXPECT_GT(soot_active, 5);
  EXPECT_GT(fuel_cut, 5);
  std::printf("closed loop: soot limit active in %d of 200 samples, fuel reduced in %d\n", soot_active, fuel_cut);
}

TEST(Empc, InvalidMeasurementFallsBackToTheLookUpTargets) {
  const LpvTable t = reference::synthetic_table();
  Empc empc(EmpcParameters{});
  EmpcInput in = operating_point();
  ASSERT_FALSE(empc.step(t, in).fallback);
  in.NOx_ppm = std::nan("");
  const EmpcOutput o = empc.step(t, in);
  EXPECT_TRUE(o.fallback);
  EXPECT_EQ(o.status, QpStatus::InvalidInput);
  EXPECT_NE(std::string(o.message).find("NOx_ppm"), std::string::npos) << o.message;
  EXPECT_EQ(o.p_im_adj_kPa, in.p_im_trg_kPa);
  EXPECT_EQ(o.w_inj_adj_mg, in.w_inj_trg_mg);
  // Recovers on the next valid sample.
  in.NOx_ppm = 900;
  EXPECT_FALSE(empc.step(t, in).fallback);
}

TEST(Empc, SolverFailureFallsBackAndSaysSo) {
  const LpvTable t = reference::synthetic_table();
  EmpcParameters p;
  p.qp.max_iterations = 1;  // the QP cannot converge: status IterationLimit
  Empc empc(p);
  const EmpcInput in = operating_point();
  const EmpcOutput o = empc.step(t, in);
  EXPECT_TRUE(o.fallback);
  EXPECT_EQ(o.status, QpStatus::IterationLimit);
  EXPECT_EQ(o.iterations, 1);
  EXPECT_NE(std::string(o.message).find("iterations"), std::string::npos) << o.message;
  EXPECT_EQ(o.p_im_adj_kPa, in.p_im_trg_kPa);
  EXPECT_EQ(o.chi_egr_adj_pct, in.chi_egr_trg_pct);
  EXPECT_EQ(o.w_inj_adj_mg, in.w_inj_trg_mg);
}

TEST(Empc, ParameterErrorsNameTheParameter) {
  EmpcParameters p;
  p.R[1] = 0;
  try {
    Empc e(p);
    FAIL();
  } catch (const ParameterError& e) {
    EXPECT_NE(std::string(e.what()).find("R must be positive"), std::string::npos);
  }
  p = EmpcParameters{};
  p.horizon = 0;
  EXPECT_THROW(Empc{p}, ParameterError);
  p = EmpcParameters{};
  p.zeta = 0;
  EXPECT_THROW(Empc{p}, ParameterError);
}

TEST(Empc, SaveRestoreReproducesTheContinuationExactly) {
  const LpvTable t = reference::synthetic_table();
  EmpcParameters p;
  p.soot_limit_enabled = true;
  p.soot_max_pct = 3.0;
  Empc empc(p);
  EmpcInput in = operating_point();
  for (int k = 0; k < 5; ++k) {
    in.NOx_ppm += 20;
    empc.step(t, in);
  }
  std::vector<double> state(empc.state_size());
  empc.save_state(state.data());
  std::vector<double> first;
  EmpcInput a = in;
  for (int k = 0; k < 5; ++k) {
    a.soot_pct += 0.1;
    first.push_back(empc.step(t, a).chi_egr_adj_pct);
  }
  Empc other(p);  // a fresh instance restored from the saved state continues identically
  other.restore_state(state.data());
  a = in;
  for (int k = 0; k < 5; ++k) {
    a.soot_pct += 0.1;
    EXPECT_EQ(other.step(t, a).chi_egr_adj_pct, first[k]) << k;
  }
}

TEST(Empc, AdjustedTargetsStayReachableByTheAirpathModelWithTheMeasuredBias) {
  // A strong NOx price pushes the targets as far as the band allows; the reach rows keep them where the
  // airpath model settles with actuators inside [actuator_min, actuator_max] once the measured bias is
  // added. Negative control: without the rows the same EMPC asks for positions outside.
  const LpvTable t = reference::synthetic_table();
  EmpcInput in = operating_point();
  const AirpathLpvModel air = t.airpath_at(in.N_e_rpm, in.w_inj_trg_mg);
  const Eigen::Matrix2d I = Eigen::Matrix2d::Identity();
  const Eigen::Matrix2d G = (I - air.A).inverse() * air.B;
  const Eigen::Vector2d Gf = (I - air.A).inverse() * air.B_f;
  auto settled_positions = [&](const EmpcOutput& o, const Eigen::Vector2d& bias) {
    const Eigen::Vector2d z(o.p_im_adj_kPa, o.chi_egr_adj_pct);
    return Eigen::Vector2d(air.v_ss + bias + G.inverse() * (z - air.z_ss - Gf * (o.w_inj_adj_mg - air.w_inj_ss_mg)));
  };
  auto settle = [&](const EmpcParameters& p) {
    Empc empc(p);
    EmpcOutput o;
    for (int k = 0; k < 30; ++k) o = empc.step(t, in);
    EXPECT_FALSE(o.fallback) << o.message;
    return std::pair{o, empc.solver().x()};
  };
  EmpcParameters free;
  free.eta = 5e-2;
  free.reachability_enabled = false;
  EmpcOutput look_up;
  look_up.p_im_adj_kPa = in.p_im_trg_kPa, look_up.chi_egr_adj_pct = in.chi_egr_trg_pct, look_up.w_inj_adj_mg = in.w_inj_trg_mg;
  const Eigen::Vector2d v_trg = settled_positions(look_up, Eigen::Vector2d::Zero());
  const Eigen::Vector2d v_free = settled_positions(settle(free).first, Eigen::Vector2d::Zero());
  ASSERT_GT((v_free - v_trg).lpNorm<Eigen::Infinity>(), 1.0) << "the NOx price must move the targets";
  // A range a quarter of the free move wide around the look-up's positions: the free solution is outside.
  EmpcParameters p = free;
  p.reachability_enabled = true;
  const Eigen::Vector2d half = 0.25 * (v_free - v_trg).cwiseAbs() + Eigen::Vector2d::Constant(0.1);
  p.actuator_min = v_trg - half;
  p.actuator_max = v_trg + half;
  ASSERT_FALSE((v_free.array() >= p.actuator_min.array()).all() && (v_free.array() <= p.actuator_max.array()).all());
  for (const Eigen::Vector2d& bias : {Eigen::Vector2d(0, 0), Eigen::Vector2d(0.1 * (v_free - v_trg))}) {
    in.actuator_bias_pct = bias;
    Empc empc(p);
    EmpcOutput o;
    for (int k = 0; k < 30; ++k) o = empc.step(t, in);
    ASSERT_FALSE(o.fallback) << o.message;
    const Eigen::Vector2d v = settled_positions(o, bias);
    EXPECT_TRUE((v.array() >= p.actuator_min.array() - 1e-6).all() && (v.array() <= p.actuator_max.array() + 1e-6).all())
        << "bias " << bias.transpose() << ": positions " << v.transpose();
    EXPECT_TRUE((v.array() <= p.actuator_min.array() + 1e-3).any() || (v.array() >= p.actuator_max.array() - 1e-3).any())
        << "a reach row must bind: " << v.transpose();
    const auto k = reference::check_kkt(empc.problem(), empc.solver().x(), empc.solver().y(), empc.solver().lambda(),
                                   empc.solver().mu());
    EXPECT_LT(k.primal, 1e-6);
    EXPECT_LT(k.stationarity, 1e-6);
  }
}

// The airpath model's steady-state positions for the targets (p, chi, w):
// v_ss + G⁻¹(z − z_ss − G_f(w − w_ss)), G = (I − A)⁻¹B, G_f = (I − A)⁻¹B_f.
Eigen::Vector2d model_positions(const AirpathLpvModel& air, double p_kPa, double chi_pct, double w_mg) {
  const Eigen::Matrix2d I = Eigen::Matrix2d::Identity();
  const Eigen::Matrix2d G = (I - air.A).inverse() * air.B;
  const Eigen::Vector2d Gf = (I - air.A).inverse() * air.B_f;
  return air.v_ss + G.inverse() * (Eigen::Vector2d(p_kPa, chi_pct) - air.z_ss - Gf * (w_mg - air.w_inj_ss_mg));
}

// The EMPC's adjusted targets after 30 samples at a fixed input, as the airpath model's positions.
Eigen::Vector2d settled_model_positions(const EmpcParameters& p, const LpvTable& t, const EmpcInput& in) {
  Empc empc(p);
  EmpcOutput o;
  for (int k = 0; k < 30; ++k) o = empc.step(t, in);
  EXPECT_FALSE(o.fallback) << o.message;
  return model_positions(t.airpath_at(in.N_e_rpm, in.w_inj_trg_mg), o.p_im_adj_kPa, o.chi_egr_adj_pct, o.w_inj_adj_mg);
}

TEST(Empc, AdjustedTargetsStayWithinTheModelWindowAroundTheLinearisationPoint) {
  // The airpath model is one linearisation at v_ss; the reach rows also keep the settled positions within
  // v_ss ± model_window_pct (widened to the look-up target's positions). Negative control: with no window
  // (and the default limits) the same NOx price moves the positions further from v_ss than the window.
  const LpvTable t = reference::synthetic_table();
  const EmpcInput in = operating_point();
  const AirpathLpvModel air = t.airpath_at(in.N_e_rpm, in.w_inj_trg_mg);
  auto settled_positions = [&](double p, double chi, double w) { return model_positions(air, p, chi, w); };
  auto settle = [&](const EmpcParameters& p) { return settled_model_positions(p, t, in); };
  EmpcParameters free;
  free.eta = 5e-2;
  free.actuator_min = Eigen::Vector2d::Constant(-1e3);
  free.actuator_max = Eigen::Vector2d::Constant(1e3);
  free.model_window_pct = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity());
  const Eigen::Vector2d v_trg = settled_positions(in.p_im_trg_kPa, in.chi_egr_trg_pct, in.w_inj_trg_mg);
  const Eigen::Vector2d v_free = settle(free);
  const Eigen::Vector2d move_free = (v_free - air.v_ss).cwiseAbs();
  ASSERT_GT(move_free.maxCoeff(), 1.0) << "the NOx price must move the positions: " << v_free.transpose();
  EmpcParameters p = free;
  p.model_window_pct = 0.5 * move_free + Eigen::Vector2d::Constant(0.1);
  const Eigen::Vector2d lo = (air.v_ss - p.model_window_pct).cwiseMin(v_trg);
  const Eigen::Vector2d hi = (air.v_ss + p.model_window_pct).cwiseMax(v_trg);
  ASSERT_FALSE((v_free.array() >= lo.array()).all() && (v_free.array() <= hi.array()).all());
  const Eigen::Vector2d v = settle(p);
  EXPECT_TRUE((v.array() >= lo.array() - 1e-6).all() && (v.array() <= hi.array() + 1e-6).all())
      << "positions " << v.transpose() << ", window [" << lo.transpose() << "] .. [" << hi.transpose() << "]";
  EXPECT_TRUE((v.array() <= lo.array() + 1e-3).any() || (v.array() >= hi.array() - 1e-3).any())
      << "a window row must bind: " << v.transpose();
}


TEST(Empc, WithABiasTheFfModelsOwnPositionsStayWithinTheFfWindow) {
  // The bias window alone holds v_ss + b + G_dc⁻¹Δz; a bias of the size of the window then lets the targets
  // need FF-model positions (without b) far from v_ss, where the FF saturated on the step/ramp tip-out and
  // the FB limit-cycled on the plant (docs, section 9.8). The reach rows also keep v_ss + G_dc⁻¹Δz within
  // v_ss ± ff_window_pct (widened to the look-up target's). Negative control: without the FF window the same
  // NOx price and bias put the FF model's positions outside it.
  const LpvTable t = reference::synthetic_table();
  EmpcInput in = operating_point();
  const AirpathLpvModel air = t.airpath_at(in.N_e_rpm, in.w_inj_trg_mg);
  auto model_positions_here = [&](double p, double chi, double w) { return model_positions(air, p, chi, w); };
  auto settle = [&](const EmpcParameters& p) { return settled_model_positions(p, t, in); };
  EmpcParameters free;
  free.eta = 5e-2;
  free.actuator_min = Eigen::Vector2d::Constant(-1e3);
  free.actuator_max = Eigen::Vector2d::Constant(1e3);
  free.model_window_pct = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity());
  free.ff_window_pct = free.model_window_pct;
  const Eigen::Vector2d move_free = (settle(free) - air.v_ss).cwiseAbs();
  ASSERT_GT(move_free.maxCoeff(), 1.0) << "the NOx price must move the positions";
  // Bias window 0.6·move around v_ss, bias 0.5·move in the direction of the free move: the bias window alone
  // leaves the FF model's positions up to 1.1·move from v_ss; the FF window is 0.3·move.
  EmpcParameters p = free;
  p.model_window_pct = 0.6 * move_free + Eigen::Vector2d::Constant(0.1);
  const Eigen::Vector2d dir = (settle(free) - air.v_ss).cwiseSign();
  in.actuator_bias_pct = -0.5 * move_free.cwiseProduct(dir);
  const Eigen::Vector2d v_trg = model_positions_here(in.p_im_trg_kPa, in.chi_egr_trg_pct, in.w_inj_trg_mg);
  EmpcParameters no_ff = p;
  const Eigen::Vector2d window = 0.3 * move_free + Eigen::Vector2d::Constant(0.1);
  const Eigen::Vector2d lo = (air.v_ss - window).cwiseMin(v_trg), hi = (air.v_ss + window).cwiseMax(v_trg);
  const Eigen::Vector2d v_no_ff = settle(no_ff);
  ASSERT_FALSE((v_no_ff.array() >= lo.array() - 1e-3).all() && (v_no_ff.array() <= hi.array() + 1e-3).all())
      << "negative control: " << v_no_ff.transpose();
  p.ff_window_pct = window;
  const Eigen::Vector2d v = settle(p);
  EXPECT_TRUE((v.array() >= lo.array() - 1e-6).all() && (v.array() <= hi.array() + 1e-6).all())
      << "FF positions " << v.transpose() << ", window [" << lo.transpose() << "] .. [" << hi.transpose() << "]";
}

// Issue 12: the emissions model's inputs are the actual p_im and chi_egr, which approach the adjusted
// targets from the measurement with the airpath model's poles. Reference: the paper's extended-state model
// (simulate_paper) driven by the increments of that first-order recursion, written here from its definition.
TEST(Empc, AirpathLagPredictionIsThePaperModelDrivenByTheLaggedInputs) {
  const LpvTable t = reference::synthetic_table();
  EmpcParameters p = unconstrained_parameters();
  p.predict_airpath_lag = true;
  Empc empc(p);
  EmpcInput in = operating_point();
  ASSERT_FALSE(empc.step(t, in).fallback);
  const Eigen::Vector2d x_prev(in.NOx_ppm, in.soot_pct);
  const EmpcOutput first = empc.step(t, in);
  const Eigen::Vector3d u_prev(first.p_im_adj_kPa, first.chi_egr_adj_pct, first.w_inj_adj_mg);
  in.NOx_ppm = 1010;
  in.soot_pct = 2.7;
  in.p_im_kPa = u_prev[0] - 30;  // a tip-in's turbo lag: p_im 30 kPa below its target
  in.chi_egr_pct = u_prev[1] + 2;
  ASSERT_EQ(empc.step(t, in).status, QpStatus::Optimal);
  const EmissionsLpvModel m = t.emissions_at(in.N_e_rpm, in.w_inj_trg_mg);
  const AirpathLpvModel air = t.airpath_at(in.N_e_rpm, in.w_inj_trg_mg);
  const int r = static_cast<int>(std::lround(t.sample_time_emissions_s / t.sample_time_airpath_s));
  Eigen::Matrix2d Ar = Eigen::Matrix2d::Identity();
  for (int q = 0; q < r; ++q) Ar *= air.A;
  const Eigen::Vector2d a(Ar(0, 0), Ar(1, 1));
  ASSERT_GT(a.minCoeff(), 0.0);
  ASSERT_LT(a.maxCoeff(), 0.999);
  const int N = p.horizon;
  Eigen::VectorXd z_act = Eigen::VectorXd::Zero(4 * N);
  Eigen::Vector2d zhat(in.p_im_kPa, in.chi_egr_pct);
  double w_last = u_prev[2];
  for (int j = 0; j < N; ++j) {
    const Eigen::Vector3d u = empc.planned_inputs().row(j).transpose();
    const Eigen::Vector2d next = a.cwiseProduct(zhat) + (Eigen::Vector2d::Ones() - a).cwiseProduct(u.head<2>());
    z_act[3 * j] = (next[0] - zhat[0]) / m.sigma_u[0];
    z_act[3 * j + 1] = (next[1] - zhat[1]) / m.sigma_u[1];
    z_act[3 * j + 2] = (u[2] - w_last) / m.sigma_u[2];
    zhat = next;
    w_last = u[2];
  }
  const Eigen::Vector3d u_prev_act(in.p_im_kPa, in.chi_egr_pct, u_prev[2]);
  const PaperSimulation s = simulate_paper(m, p, in, x_prev, u_prev_act, z_act);
  EXPECT_LT((s.X - empc.predicted_states()).cwiseAbs().maxCoeff(), 1e-8)
      << "lagged\n" << s.X << "\nEMPC\n" << empc.predicted_states();
  // The lag matters: the same plan read with actual = target predicts visibly different emissions.
  const PaperSimulation no_lag = simulate_paper(m, p, in, x_prev, u_prev, empc.solver().x());
  EXPECT_GT(((no_lag.X - s.X).col(1)).cwiseAbs().maxCoeff(), 0.05);
}

TEST(Empc, WithoutTheLagOptionTheMeasuredAirpathChangesNothing) {
  const LpvTable t = reference::synthetic_table();
  EmpcParameters p;
  p.soot_limit_enabled = true;
  p.soot_max_pct = 2.5;
  Empc a(p), b(p);
  EmpcInput in = operating_point();
  ASSERT_FALSE(a.step(t, in).fallback);
  ASSERT_FALSE(b.step(t, in).fallback);
  EmpcInput measured = in;
  measured.p_im_kPa = in.p_im_trg_kPa - 25;
  measured.chi_egr_pct = in.chi_egr_trg_pct + 3;
  const QpProblem& qa = a.build(t, in);
  const QpProblem& qb = b.build(t, measured);
  EXPECT_EQ(qa.f, qb.f);
  EXPECT_EQ(qa.A, qb.A);
  EXPECT_EQ(qa.ub, qb.ub);
  EXPECT_EQ(qa.lb, qb.lb);
}

// Issue 12: with free_response_from_model the free response continues the model's own predicted increment, and
// the measurement sets only the level. Where the plant did what the model predicted, the QP is the paper's bit for
// bit; a measured soot off the prediction by δ moves every soot row's bound by exactly δ (a level, not a trend the
// horizon extrapolates), while the paper's measured increment turns the same δ into a growing excursion.
TEST(Empc, FreeResponseFromTheModelContinuesItsOwnIncrement) {
  const LpvTable t = reference::synthetic_table();
  EmpcParameters p;
  p.soot_limit_enabled = true;
  p.soot_max_pct = 2.5;
  EmpcParameters pm = p;
  pm.free_response_from_model = true;
  Empc paper(p), model(pm);
  EmpcInput in = operating_point();
  in.w_inj_trg_mg = 66;  // a fuel step, so that the plan moves and the model predicts an increment
  ASSERT_FALSE(paper.step(t, in).fallback);
  ASSERT_FALSE(model.step(t, in).fallback);
  ASSERT_EQ(paper.predicted_states(), model.predicted_states()) << "the first sample has no increment in either";
  EmpcInput as_predicted = in;
  as_predicted.NOx_ppm = model.predicted_states()(0, 0);
  as_predicted.soot_pct = model.predicted_states()(0, 1);
  ASSERT_GT(std::abs(as_predicted.NOx_ppm - in.NOx_ppm), 1e-3) << "the test needs a predicted increment";
  const QpProblem qp_paper = paper.build(t, as_predicted);
  const QpProblem qp_model = model.build(t, as_predicted);
  EXPECT_LT((qp_paper.ub - qp_model.ub).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_EQ(qp_paper.f, qp_model.f);
  EmpcInput off = as_predicted;
  const double delta = 0.3;
  off.soot_pct += delta;
  const QpProblem off_model = model.build(t, off);
  const QpProblem off_paper = paper.build(t, off);
  const int N = pm.horizon;
  for (int r = 0; r < N; ++r) {
    EXPECT_NEAR(qp_model.ub[r] - off_model.ub[r], delta, 1e-9) << "soot row " << r;
  }
  EXPECT_GT(qp_paper.ub[N - 1] - off_paper.ub[N - 1], 1.5 * delta) << "the paper's extrapolates the increment";
}

// The soot limit's fuel authority: released on the plan's need alone (soot_fuel_release_on_prediction), or only
// while the measured soot is also above the tightened limit.
TEST(Empc, SootFuelAuthorityReleasedOnThePredictionAlone) {
  const LpvTable t = reference::synthetic_table();
  EmpcParameters p;
  p.soot_limit_enabled = true;
  p.soot_fuel_min_fraction = 0.65;
  EmpcInput in = operating_point();
  p.soot_max_pct = in.soot_pct + 0.05;  // the measured soot stays below the limit
  EmpcParameters pr = p;
  pr.soot_fuel_release_on_prediction = true;
  Empc measured(p), predicted(pr);
  ASSERT_FALSE(measured.step(t, in).fallback);
  ASSERT_FALSE(predicted.step(t, in).fallback);
  EmpcInput tip_in = in;  // the demand steps up: the plan's fuel rise predicts soot above the limit
  tip_in.w_inj_trg_mg = 1.5 * in.w_inj_trg_mg;
  const EmpcOutput om = measured.step(t, tip_in);
  const EmpcOutput op = predicted.step(t, tip_in);
  ASSERT_EQ(om.status, QpStatus::Optimal);
  ASSERT_EQ(op.status, QpStatus::Optimal);
  ASSERT_GT(om.soot_slack_pct, 1e-3) << "the test needs a plan that needs slack within the paper's bound";
  EXPECT_GE(om.w_inj_adj_mg, p.fuel_min_fraction * tip_in.w_inj_trg_mg - 1e-6) << "not released: measured soot below";
  EXPECT_LT(op.w_inj_adj_mg, p.fuel_min_fraction * tip_in.w_inj_trg_mg - 1e-3) << "released on the prediction";
  EXPECT_GE(op.w_inj_adj_mg, pr.soot_fuel_min_fraction * tip_in.w_inj_trg_mg - 1e-6);
}

// The soot rows are tightened by soot_margin_rms × the LPV soot model's one-step RMS residual at ρ_k (the fit
// report times σ_soot, bilinear between grid points); everything else stays.
TEST(Empc, SootMarginTightensTheSootRowsByTheModelsOwnResidual) {
  LpvTable t = reference::synthetic_table();
  // A residual of 0.4 % opacity at every point, whatever σ_soot is there: the margin is 0.4 % anywhere.
  for (int i = 0; i < t.num_speeds(); ++i)
    for (int j = 0; j < t.num_fuels(); ++j) t.point(i, j).fit.emissions_rms[1] = 0.4 / t.point(i, j).emissions.sigma_x[1];
  EmpcParameters p;
  p.soot_limit_enabled = true;
  p.soot_max_pct = 3.0;
  p.zeta = 50;
  EmpcInput in = operating_point();
  in.N_e_rpm = 0.5 * (t.speeds_rpm()[0] + t.speeds_rpm()[1]);  // between grid points
  Empc plain(p);
  p.soot_margin_rms = 1.0;
  Empc tight(p);
  const QpProblem q0 = plain.build(t, in);
  const QpProblem& q1 = tight.build(t, in);
  const int N = p.horizon;
  for (int j = 0; j < N; ++j) EXPECT_NEAR(q0.ub[j] - q1.ub[j], 0.4, 1e-12) << "soot row " << j;
  EXPECT_EQ(q0.ub.tail(5 * N), q1.ub.tail(5 * N));
  EXPECT_EQ(q0.A, q1.A);
  // Solved, the predicted soot stays below soot_max − margin up to the slack.
  in.soot_pct = 3.5;
  ASSERT_EQ(tight.step(t, in).status, QpStatus::Optimal);
  for (int j = 0; j < N; ++j)
    EXPECT_LE(tight.predicted_states()(j, 1), p.soot_max_pct - 0.4 + tight.planned_slack()[j] + 1e-6);
  p.soot_margin_rms = -1;
  EXPECT_THROW(Empc{p}, ParameterError);
}

// Under the soot limit the fuel cut is the transient lever against soot: the reach rows are judged at the
// demanded fuel (no fuel column), so a cut does not pull the p_im target down. Without it they follow w_j.
TEST(Empc, UnderTheSootLimitReachIsJudgedAtTheDemandedFuel) {
  const LpvTable t = reference::synthetic_table();
  EmpcParameters p;
  const EmpcInput in = operating_point();
  const int N = p.horizon;
  auto fuel_column_norm = [&](bool limit) {
    p.soot_limit_enabled = limit;
    Empc e(p);
    const QpProblem& q = e.build(t, in);
    double n = 0;
    for (int r = 4 * N; r < 6 * N; ++r)
      for (int i = 0; i < N; ++i) n = std::max(n, std::abs(q.A(r, 3 * i + 2)));
    return n;
  };
  EXPECT_GT(fuel_column_norm(false), 1e-6);
  EXPECT_EQ(fuel_column_norm(true), 0.0);
}

// The soot limit's own fuel authority: used only when the plan cannot meet the limit within the paper's 0.9
// and the measured soot is above the (tightened) limit; never for the NOx price alone.
TEST(Empc, SootFuelAuthorityIsReleasedOnlyWhileTheMeasuredSootViolatesTheLimit) {
  const LpvTable t = reference::synthetic_table();
  EmpcParameters p;
  p.soot_limit_enabled = true;
  p.soot_max_pct = 2.0;
  p.zeta = 500;
  p.eta = 5e-2;
  p.R = Eigen::Vector3d(0.05, 0.05, 0.05);
  p.reachability_enabled = false;
  p.soot_fuel_min_fraction = 0.6;
  EmpcInput in = operating_point();
  auto lowest_fuel_fraction = [&](double soot_pct) {
    Empc e(p);
    in.soot_pct = soot_pct;
    double lowest = 1;
    for (int k = 0; k < 10; ++k) {
      const EmpcOutput o = e.step(t, in);
      EXPECT_EQ(o.status, QpStatus::Optimal) << o.message;
      for (int j = 0; j < p.horizon; ++j) {
        const double f = e.planned_inputs()(j, 2) / in.w_inj_trg_mg;
        EXPECT_GE(f, p.soot_fuel_min_fraction - 1e-9);
        lowest = std::min(lowest, f);
      }
    }
    return lowest;
  };
  // Far above the limit: the plan goes below the paper's bound.
  EXPECT_LT(lowest_fuel_fraction(6.0), p.fuel_min_fraction - 0.01);
  // Measured below the limit: the paper's bound holds, whatever the NOx price would buy.
  EXPECT_GE(lowest_fuel_fraction(1.0), p.fuel_min_fraction - 1e-9);
  // Without the soot limit the authority is never used.
  p.soot_limit_enabled = false;
  EXPECT_GE(lowest_fuel_fraction(6.0), p.fuel_min_fraction - 1e-9);
}

// Issue 12: the prediction horizon N_p > N (prediction_horizon). The QP's cost, written out from the paper's problem:
// the stage cost summed over j = 0..N_p−1 (inputs) and j = 1..N_p (NOx) with the plan held after its N moves, the
// emissions model driven by the *actual* p_im, chi_egr approaching the held plan with the airpath lag, and each of the
// N soot slacks priced ζ N_p / N. Checked through the QP's objective at random plans (differences, so the constant
// drops out), independent of the condensing code.
double held_plan_cost(const EmissionsLpvModel& m, const Eigen::Vector2d& lag, const EmpcParameters& p, const EmpcInput& in,
                      const Eigen::Vector2d& x_prev, const Eigen::Vector3d& u_prev, const Eigen::VectorXd& z, int Np) {
  const int N = p.horizon;
  const PaperExtendedModel model(m);
  const Eigen::Vector3d act_prev(in.p_im_kPa, in.chi_egr_pct, u_prev[2]);  // the emissions model's last input
  PaperExtendedModel::State ext = model.state(Eigen::Vector2d(in.NOx_ppm, in.soot_pct), x_prev, act_prev);
  Eigen::Vector3d u = u_prev, act = act_prev;
  double cost = 0;
  for (int j = 0; j < Np; ++j) {
    const Eigen::Vector3d du = j < N ? Eigen::Vector3d(z.segment<3>(3 * j)) : Eigen::Vector3d::Zero();
    u += m.sigma_u.cwiseProduct(du);  // the planned target, held after the last move
    Eigen::Vector3d next = u;
    for (int c = 0; c < 2; ++c) next[c] = lag[c] * act[c] + (1 - lag[c]) * u[c];
    ext = model.A * ext + model.B * (next - act).cwiseQuotient(m.sigma_u);
    act = next;
    const Eigen::Vector2d x = model.emissions(ext);
    cost += p.alpha * std::pow(in.p_im_trg_kPa - u[0], 2) + p.beta * std::pow(in.chi_egr_trg_pct - u[1], 2) +
            p.gamma * (in.w_inj_trg_mg - u[2]) + p.eta * x[0] + du.dot(p.R.asDiagonal() * du);
    if (j < N) cost += p.zeta * Np / N * z[3 * N + j];
  }
  return cost;
}

// The QP built at a third sample from a known memory (u_{k−1} = the EMPC's first output, x_{k−1} = the first
// measurement), with the emissions moved and, with the lag predicted, the turbo behind its target.
struct BuiltQp {
  QpProblem qp;
  EmpcInput in;
  Eigen::Vector2d x_prev;
  Eigen::Vector3d u_prev;
};
BuiltQp build_from_a_known_memory(const LpvTable& t, const EmpcParameters& p) {
  Empc empc(p);
  EmpcInput in = operating_point();
  in.p_im_kPa = in.p_im_trg_kPa;
  in.chi_egr_pct = in.chi_egr_trg_pct;
  EXPECT_FALSE(empc.step(t, in).fallback);  // initialises the memory: u_{k−1} = look-up targets, x_{k−1} = measured
  BuiltQp b;
  b.x_prev = Eigen::Vector2d(in.NOx_ppm, in.soot_pct);
  const EmpcOutput first = empc.step(t, in);
  EXPECT_FALSE(first.fallback);
  b.u_prev = Eigen::Vector3d(first.p_im_adj_kPa, first.chi_egr_adj_pct, first.w_inj_adj_mg);
  in.NOx_ppm = 1010;
  in.soot_pct = 2.7;
  in.p_im_kPa = b.u_prev[0] - 20;  // the turbo behind its target: the lag has its own approach to predict
  in.chi_egr_pct = b.u_prev[1] + 1.5;
  b.qp = empc.build(t, in);
  b.in = in;
  return b;
}

// The QP's objective at random plans (differences, so the constant drops out) against a cost written out independently.
void expect_objective_is(const BuiltQp& b, int N, const std::function<double(const Eigen::VectorXd&)>& written_out,
                         const std::string& what) {
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(4 * N);
  const double c0 = written_out(zero), q0 = b.qp.objective(zero);
  std::srand(12);
  for (int trial = 0; trial < 5; ++trial) {
    Eigen::VectorXd z = Eigen::VectorXd::Random(4 * N);
    z.tail(N) = z.tail(N).cwiseAbs();
    const double direct = written_out(z) - c0;
    EXPECT_NEAR(b.qp.objective(z) - q0, direct, 1e-8 * std::max(1.0, std::abs(direct))) << what << ", trial " << trial;
  }
}

TEST(Empc, PredictionHorizonSumsThePapersStageCostOverTheHeldPlan) {
  const LpvTable t = reference::synthetic_table();
  EmpcParameters p = unconstrained_parameters();
  p.predict_airpath_lag = true;
  const int N = p.horizon;
  const EmissionsLpvModel m = t.emissions_at(operating_point().N_e_rpm, operating_point().w_inj_trg_mg);
  const Eigen::Vector2d lag = predicted_airpath_lag(t.airpath_at(operating_point().N_e_rpm, operating_point().w_inj_trg_mg),
                                                    airpath_steps_per_sample(t));
  ASSERT_GT(lag.minCoeff(), 0.0);
  // 0 (the default) and N are the paper's horizon; 30 > N holds the plan for 30 − N samples.
  for (const int horizon_setting : {0, N, 30}) {
    p.prediction_horizon = horizon_setting;
    const int Np = std::max(horizon_setting, N);
    const BuiltQp b = build_from_a_known_memory(t, p);
    expect_objective_is(
        b, N, [&](const Eigen::VectorXd& z) { return held_plan_cost(m, lag, p, b.in, b.x_prev, b.u_prev, z, Np); },
        "prediction_horizon " + std::to_string(horizon_setting));
    if (Np == N) continue;
    // The held tail is in the cost: the same plans priced over N alone differ.
    EmpcParameters pN = p;
    pN.prediction_horizon = 0;
    std::srand(12);
    const Eigen::VectorXd zero = Eigen::VectorXd::Zero(4 * N);
    for (int trial = 0; trial < 5; ++trial) {
      Eigen::VectorXd z = Eigen::VectorXd::Random(4 * N);
      z.tail(N) = z.tail(N).cwiseAbs();
      const double over_Np = held_plan_cost(m, lag, p, b.in, b.x_prev, b.u_prev, z, Np) -
                             held_plan_cost(m, lag, p, b.in, b.x_prev, b.u_prev, zero, Np);
      const double over_N = held_plan_cost(m, lag, pN, b.in, b.x_prev, b.u_prev, z, N) -
                            held_plan_cost(m, lag, pN, b.in, b.x_prev, b.u_prev, zero, N);
      EXPECT_GT(std::abs(over_Np - over_N), 1e-3 * std::max(1.0, std::abs(over_Np))) << "trial " << trial;
    }
  }
}

// N_p ≤ N (0, the default, or N itself) is the paper's problem: without the lag option, the QP's objective is the
// paper's stage cost over N samples from its extended-state model (simulate_paper, the pre-N_p problem), and the two
// settings build the same QP bit for bit; a longer N_p changes the cost only, not the rows.
TEST(Empc, PredictionHorizonAtTheMovesHorizonIsThePapersQp) {
  const LpvTable t = reference::synthetic_table();
  const int N = EmpcParameters{}.horizon;
  for (const int horizon_setting : {0, N}) {
    EmpcParameters paper = unconstrained_parameters();
    paper.prediction_horizon = horizon_setting;
    const BuiltQp b = build_from_a_known_memory(t, paper);
    const EmissionsLpvModel m = t.emissions_at(b.in.N_e_rpm, b.in.w_inj_trg_mg);
    expect_objective_is(
        b, N, [&](const Eigen::VectorXd& z) { return simulate_paper(m, paper, b.in, b.x_prev, b.u_prev, z).cost; },
        "paper's cost, prediction_horizon " + std::to_string(horizon_setting));
  }
  EmpcParameters p;
  p.soot_limit_enabled = true;
  p.soot_max_pct = 2.5;
  p.predict_airpath_lag = true;
  EmpcParameters pN = p, pLong = p;
  pN.prediction_horizon = p.horizon;
  pLong.prediction_horizon = 3 * p.horizon;
  Empc a(p), b(pN), c(pLong);
  EmpcInput in = operating_point();
  in.p_im_kPa = in.p_im_trg_kPa - 15;
  in.chi_egr_pct = in.chi_egr_trg_pct;
  const QpProblem qa = a.build(t, in);
  const QpProblem qb = b.build(t, in);
  EXPECT_EQ(qa.H, qb.H);
  EXPECT_EQ(qa.f, qb.f);
  EXPECT_EQ(qa.A, qb.A);
  EXPECT_EQ(qa.ub, qb.ub);
  const QpProblem& qc = c.build(t, in);
  EXPECT_EQ(qc.A, qa.A);  // the rows stay N's
  EXPECT_EQ(qc.ub, qa.ub);
  EXPECT_GT((qc.f - qa.f).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_EQ(c.num_variables(), a.num_variables());
  EXPECT_THROW(Empc([] { EmpcParameters q; q.prediction_horizon = -1; return q; }()), ParameterError);
}

}  // namespace
}  // namespace dieselmpc::hierarchicalmpc
