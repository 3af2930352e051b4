// QP solver against the KKT conditions, a brute-force active-set enumeration and NLopt SLSQP.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>

#include "alloc_counter.hpp"
#include "dieselmpc/hierarchicalmpc/qp_cholesky.hpp"
#include "dieselmpc/hierarchicalmpc/qp_solver.hpp"
#include "dieselmpc/hierarchicalmpc/reference/qp_reference.hpp"

namespace dieselmpc::hierarchicalmpc {
namespace {

using reference::check_kkt;
constexpr double kInf = std::numeric_limits<double>::infinity();

QpSettings tight() {
  QpSettings s;
  s.tol_feasibility = s.tol_stationarity = s.tol_complementarity = 1e-11;
  return s;
}

void expect_kkt(const QpProblem& p, const QpSolver& s, double tol) {
  const auto k = check_kkt(p, s.x(), s.y(), s.lambda(), s.mu());
  const double scale = std::max(1.0, s.x().lpNorm<Eigen::Infinity>());
  EXPECT_LT(k.stationarity, tol * std::max(1.0, p.f.lpNorm<Eigen::Infinity>()));
  EXPECT_LT(k.primal, tol * scale);
  EXPECT_LT(k.dual_sign, tol);
  EXPECT_LT(k.complementarity, tol * std::max(1.0, std::abs(s.result().objective)));
  // The solver's own report agrees with the independent check.
  EXPECT_NEAR(s.result().kkt.stationarity, k.stationarity, 1e-9 * std::max(1.0, p.f.lpNorm<Eigen::Infinity>()));
  EXPECT_NEAR(s.result().kkt.primal_feasibility, k.primal, 1e-9 * scale);
}

TEST(QpSolver, UnconstrainedMatchesClosedForm) {
  std::mt19937 rng(1);
  QpProblem p(6, 0, 0);
  p.H = reference::random_spd(6, 100.0, rng);
  p.f.setLinSpaced(6, -2.0, 3.0);
  QpSolver s;
  ASSERT_EQ(s.solve(p).status, QpStatus::Optimal) << s.result().message.data();
  const Eigen::VectorXd xs = p.H.llt().solve(-p.f);
  EXPECT_LT((s.x() - xs).norm(), 1e-8 * xs.norm());
  EXPECT_LE(s.result().iterations, 2);
}

TEST(QpSolver, EqualityConstrainedMatchesKktSolve) {
  std::mt19937 rng(2);
  QpProblem p = reference::random_feasible_qp(7, 0, 3, 10.0, rng, false);
  QpSolver s;
  ASSERT_EQ(s.solve(p, tight()).status, QpStatus::Optimal) << s.result().message.data();
  Eigen::MatrixXd K = Eigen::MatrixXd::Zero(10, 10);
  K.topLeftCorner(7, 7) = p.H;
  K.topRightCorner(7, 3) = p.Aeq.transpose();
  K.bottomLeftCorner(3, 7) = p.Aeq;
  Eigen::VectorXd r(10);
  r << -p.f, p.beq;
  const Eigen::VectorXd sol = K.fullPivLu().solve(r);
  EXPECT_LT((s.x() - sol.head(7)).norm(), 1e-8);
  EXPECT_LT((s.y() - sol.tail(3)).norm(), 1e-7);
}

TEST(QpSolver, SmallRandomProblemsMatchBruteForceEnumeration) {
  std::mt19937 rng(3);
  int compared = 0;
  for (int trial = 0; trial < 60; ++trial) {
    const int n = 2 + trial % 3, m = 1 + trial % 4, meq = trial % 5 == 0 ? 1 : 0;
    QpProblem p = reference::random_feasible_qp(n, m, meq, 30.0, rng);
    QpSolver s;
    ASSERT_EQ(s.solve(p, tight()).status, QpStatus::Optimal) << "trial " << trial << ": " << s.result().message.data();
    expect_kkt(p, s, 1e-8);
    const auto ref = reference::brute_force_qp(p);
    ASSERT_TRUE(ref.has_value()) << "trial " << trial;
    EXPECT_LT((s.x() - *ref).lpNorm<Eigen::Infinity>(), 1e-6) << "trial " << trial;
    ++compared;
  }
  EXPECT_EQ(compared, 60);
}

TEST(QpSolver, SmallRandomProblemsMatchNloptSlsqp) {
  std::mt19937 rng(4);
  for (int trial = 0; trial < 30; ++trial) {
    QpProblem p = reference::random_feasible_qp(5, 6, 0, 10.0, rng);
    QpSolver s;
    ASSERT_EQ(s.solve(p).status, QpStatus::Optimal) << s.result().message.data();
    const auto ref = reference::nlopt_qp(p, Eigen::VectorXd::Zero(5));
    ASSERT_TRUE(ref.has_value());
    // SLSQP may stop slightly early; the IPM's point must be at least as good and close.
    EXPECT_LE(p.objective(s.x()), p.objective(*ref) + 1e-7) << "trial " << trial;
    EXPECT_LT((s.x() - *ref).lpNorm<Eigen::Infinity>(), 1e-4) << "trial " << trial;
  }
}

// One solver object re-sized between problems of different shapes (with and without equalities) solves
// each as a fresh object does: resize() leaves no state of the previous size behind. Under UBSan this also
// covers issue 18 item 5 (resize move-assigned a never-initialised Eigen LLT).
TEST(QpSolver, ResizedSolverMatchesAFreshOne) {
  std::mt19937 rng(11);
  QpSolver reused;
  const int shapes[][3] = {{10, 12, 2}, {40, 40, 0}, {6, 3, 1}, {40, 60, 4}, {10, 12, 2}};
  for (const auto& sh : shapes) {
    const QpProblem p = reference::random_feasible_qp(sh[0], sh[1], sh[2], 1e2, rng);
    QpSolver fresh;
    ASSERT_EQ(fresh.solve(p).status, QpStatus::Optimal) << fresh.result().message.data();
    ASSERT_EQ(reused.solve(p).status, QpStatus::Optimal) << reused.result().message.data();
    EXPECT_EQ(reused.num_variables(), sh[0]);
    EXPECT_EQ(reused.result().iterations, fresh.result().iterations);
    EXPECT_LT((reused.x() - fresh.x()).lpNorm<Eigen::Infinity>(), 1e-12 * std::max(1.0, fresh.x().lpNorm<Eigen::Infinity>()));
    expect_kkt(p, reused, 1e-6);
  }
}

TEST(QpSolver, MpcSizedProblemsMeetKkt) {
  std::mt19937 rng(5);
  for (int trial = 0; trial < 20; ++trial) {
    QpProblem p = reference::random_feasible_qp(40, 40, trial % 2 ? 4 : 0, 1e3, rng);
    QpSolver s;
    ASSERT_EQ(s.solve(p).status, QpStatus::Optimal) << s.result().message.data();
    EXPECT_LT(s.result().iterations, 30);
    expect_kkt(p, s, 1e-6);
  }
}

TEST(QpSolver, IllConditionedProblemsMeetKkt) {
  std::mt19937 rng(6);
  for (double cond : {1e6, 1e8, 1e10}) {
    for (int trial = 0; trial < 5; ++trial) {
      QpProblem p = reference::random_feasible_qp(20, 15, 0, cond, rng);
      QpSolver s;
      ASSERT_EQ(s.solve(p).status, QpStatus::Optimal) << "cond " << cond << ": " << s.result().message.data();
      expect_kkt(p, s, 1e-6);
      const auto ref = reference::nlopt_qp(p, s.x());  // polished from our point: must not find a better one
      if (ref) {
        EXPECT_GE(p.objective(*ref), p.objective(s.x()) - 1e-6 * std::max(1.0, std::abs(p.objective(s.x()))));
      }
    }
  }
}

TEST(QpSolver, DegenerateProblems) {
  // Duplicated rows, a row with lb == ub, and a weakly active constraint (zero multiplier at the optimum).
  QpProblem p(3, 0, 4);
  p.H = Eigen::Matrix3d::Identity();
  p.f << -1, -1, 0;  // unconstrained optimum (1, 1, 0)
  p.A.row(0) << 1, 1, 0;  p.ub[0] = 2;  // weakly active: the unconstrained optimum lies on it
  p.A.row(1) << 1, 1, 0;  p.ub[1] = 2;  // duplicate
  p.A.row(2) << 0, 0, 1;  p.lb[2] = 0.5; p.ub[2] = 0.5;  // equality written as two-sided row
  p.A.row(3) << 1, 0, 0;  p.lb[3] = -kInf; p.ub[3] = kInf;  // row with no bounds
  QpSolver s;
  ASSERT_EQ(s.solve(p).status, QpStatus::Optimal) << s.result().message.data();
  expect_kkt(p, s, 1e-6);
  // A weakly active constraint makes s and z both vanish like √gap: tight tolerances for the point itself.
  ASSERT_EQ(s.solve(p, tight()).status, QpStatus::Optimal) << s.result().message.data();
  // (gap 1e-11 → x within ~√1e-11 along the weakly active direction).
  EXPECT_NEAR(s.x()[0], 1.0, 1e-5);
  EXPECT_NEAR(s.x()[1], 1.0, 1e-5);
  EXPECT_NEAR(s.x()[2], 0.5, 1e-7);
  expect_kkt(p, s, 1e-6);
  const auto ref = reference::brute_force_qp(p);
  ASSERT_TRUE(ref);
  EXPECT_LT((s.x() - *ref).norm(), 1e-5);
}

TEST(QpSolver, EdgeCases) {
  QpSolver s;
  QpProblem empty(0, 0, 0);
  EXPECT_EQ(s.solve(empty).status, QpStatus::Optimal);
  // One variable, bounds only: min (x − 3)² on [−1, 2] → x = 2 with bound multiplier 2.
  QpProblem one(1, 0, 0);
  one.H(0, 0) = 2;
  one.f[0] = -6;
  one.xlb[0] = -1;
  one.xub[0] = 2;
  ASSERT_EQ(s.solve(one).status, QpStatus::Optimal) << s.result().message.data();
  EXPECT_NEAR(s.x()[0], 2.0, 1e-7);
  EXPECT_NEAR(s.mu()[0], 2.0, 1e-6);
  // A fixed variable (xlb = xub) next to a free one.
  QpProblem fixed(2, 0, 0);
  fixed.H.setIdentity();
  fixed.f << 1, 1;
  fixed.xlb[0] = fixed.xub[0] = 0.25;
  ASSERT_EQ(s.solve(fixed).status, QpStatus::Optimal) << s.result().message.data();
  EXPECT_NEAR(s.x()[0], 0.25, 1e-7);
  EXPECT_NEAR(s.x()[1], -1.0, 1e-7);
  // Sizes change between solves: the workspace follows.
  QpProblem big(5, 1, 2);
  big.H.setIdentity();
  big.Aeq.setOnes();
  big.beq << 1;
  ASSERT_EQ(s.solve(big, {}, true).status, QpStatus::Optimal);
  EXPECT_FALSE(s.result().warm_started);
  EXPECT_NEAR(s.x().sum(), 1.0, 1e-9);
}

TEST(QpSolver, LinearProgramWithZeroHessian) {
  // min -x0 - 2 x1  s.t. x0 + x1 ≤ 4, x0 + 3 x1 ≤ 6, x ≥ 0  → vertex (3, 1), objective -5.
  QpProblem p(2, 0, 2);
  p.f << -1, -2;
  p.A << 1, 1, 1, 3;
  p.ub << 4, 6;
  p.xlb.setZero();
  QpSolver s;
  ASSERT_EQ(s.solve(p).status, QpStatus::Optimal) << s.result().message.data();
  EXPECT_NEAR(s.x()[0], 3.0, 1e-6);
  EXPECT_NEAR(s.x()[1], 1.0, 1e-6);
  EXPECT_NEAR(s.result().objective, -5.0, 1e-6);
  // Dual by hand: λ = (0.5, 0.5).
  EXPECT_NEAR(s.lambda()[0], 0.5, 1e-6);
  EXPECT_NEAR(s.lambda()[1], 0.5, 1e-6);
}

TEST(QpSolver, DetectsPrimalInfeasibility) {
  QpProblem p(2, 0, 2);
  p.H = Eigen::Matrix2d::Identity();
  p.A << 1, 1, 1, 1;
  p.lb << 2, -kInf;
  p.ub << kInf, 1;  // x0 + x1 ≥ 2 and x0 + x1 ≤ 1
  QpSolver s;
  EXPECT_EQ(s.solve(p).status, QpStatus::PrimalInfeasible) << s.result().message.data();
  EXPECT_LT(s.result().iterations, 60);

  // Equality against bounds.
  QpProblem q(3, 1, 0);
  q.H = Eigen::Matrix3d::Identity();
  q.Aeq << 1, 1, 1;
  q.beq << 5;
  q.xlb.setConstant(0);
  q.xub.setConstant(1);
  EXPECT_EQ(s.solve(q).status, QpStatus::PrimalInfeasible) << s.result().message.data();

  // Random infeasible: a feasible problem plus a row contradicting a combination of two others.
  std::mt19937 rng(7);
  for (int trial = 0; trial < 10; ++trial) {
    QpProblem r = reference::random_feasible_qp(10, 8, 0, 10.0, rng, false);
    r.A.row(0).setRandom();
    r.A.row(1) = -r.A.row(0);
    r.lb[0] = 1.0; r.ub[0] = kInf;
    r.lb[1] = 0.0; r.ub[1] = kInf;  // a x ≥ 1 and −a x ≥ 0
    EXPECT_EQ(s.solve(r).status, QpStatus::PrimalInfeasible) << "trial " << trial << ": " << s.result().message.data();
  }
}

// The multipliers returned with PrimalInfeasible form a Farkas certificate, checked from the data alone:
// y, z ≥ 0 (split per side) with Aeqᵀy + Gᵀz ≈ 0 and beqᵀy + hᵀz < 0.
void expect_farkas(const QpProblem& p, const QpSolver& s) {
  const Eigen::VectorXd lam = s.lambda(), mu = s.mu();
  double scale = std::max({s.y().lpNorm<Eigen::Infinity>(), lam.lpNorm<Eigen::Infinity>(), mu.lpNorm<Eigen::Infinity>()});
  ASSERT_GT(scale, 0);
  Eigen::VectorXd g = p.A.transpose() * lam + mu;
  double b = 0;
  if (p.beq.size()) {
    g += p.Aeq.transpose() * s.y();
    b += p.beq.dot(s.y());
  }
  for (int i = 0; i < p.num_inequalities(); ++i) b += lam[i] > 0 ? lam[i] * p.ub[i] : lam[i] < 0 ? lam[i] * p.lb[i] : 0.0;
  for (int i = 0; i < p.num_variables(); ++i) b += mu[i] > 0 ? mu[i] * p.xub[i] : mu[i] < 0 ? mu[i] * p.xlb[i] : 0.0;
  EXPECT_LT(g.lpNorm<Eigen::Infinity>() / scale, 1e-6);
  EXPECT_LT(b / scale, -1e-3);
}

TEST(QpSolver, InfeasibilityCertificatesVerifyIndependently) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    // Random rows plus a row band that contradicts a positive combination of two other rows.
    QpProblem r = reference::random_feasible_qp(8, 6, trial % 3 == 0 ? 2 : 0, 10.0, rng, true);
    const double a = 0.5 + u(rng), b = 0.5 + u(rng);
    r.A.row(5) = a * r.A.row(0) + b * r.A.row(1);
    r.lb[0] = -kInf; r.ub[0] = 0.0;
    r.lb[1] = -kInf; r.ub[1] = 0.0;
    r.lb[5] = 1.0; r.ub[5] = kInf;  // a·(≤ 0) + b·(≤ 0) ≥ 1 is impossible
    QpSolver s;
    ASSERT_EQ(s.solve(r).status, QpStatus::PrimalInfeasible) << "trial " << trial << ": " << s.result().message.data();
    expect_farkas(r, s);
  }
}

TEST(QpSolver, CrossedBoundsAreReportedWithTheirIndex) {
  QpProblem p(2, 0, 1);
  p.H = Eigen::Matrix2d::Identity();
  p.xlb << 0, 3;
  p.xub << 1, 2;
  QpSolver s;
  EXPECT_EQ(s.solve(p).status, QpStatus::PrimalInfeasible);
  EXPECT_NE(std::strstr(s.result().message.data(), "at 1"), nullptr) << s.result().message.data();
}

TEST(QpSolver, DetectsDualInfeasibility) {
  QpProblem p(2, 0, 0);  // LP: min −x0 with x ≥ 0
  p.f << -1, 0;
  p.xlb.setZero();
  QpSolver s;
  EXPECT_EQ(s.solve(p).status, QpStatus::DualInfeasible) << s.result().message.data();

  QpProblem q(3, 0, 1);  // QP with a flat direction along which the cost decreases
  q.H.diagonal() << 1, 1, 0;
  q.f << 0, 0, -1;
  q.A << 1, 0, -1;
  q.ub << 1;  // x0 − x2 ≤ 1 does not stop x2 → +∞
  EXPECT_EQ(s.solve(q).status, QpStatus::DualInfeasible) << s.result().message.data();
}

TEST(QpSolver, InvalidInputNamesTheEntry) {
  QpProblem p(3, 0, 2);
  p.H = Eigen::Matrix3d::Identity();
  p.A.setOnes();
  p.ub.setOnes();
  QpSolver s;
  p.f[1] = std::nan("");
  EXPECT_EQ(s.solve(p).status, QpStatus::InvalidInput);
  EXPECT_NE(std::strstr(s.result().message.data(), "f(1)"), nullptr) << s.result().message.data();
  p.f[1] = 0;
  p.A(1, 2) = kInf;
  EXPECT_EQ(s.solve(p).status, QpStatus::InvalidInput);
  EXPECT_NE(std::strstr(s.result().message.data(), "A(1,2)"), nullptr) << s.result().message.data();
  p.A(1, 2) = 1;
  p.H(0, 1) = 0.5;  // not symmetric
  EXPECT_EQ(s.solve(p).status, QpStatus::InvalidInput);
  p.H(0, 1) = 0;
  p.lb[0] = kInf;
  EXPECT_EQ(s.solve(p).status, QpStatus::InvalidInput);
  p.lb[0] = -kInf;
  p.f.resize(2);
  EXPECT_EQ(s.solve(p).status, QpStatus::InvalidInput);
}

TEST(QpSolver, NonConvexHessianIsANumericalFailureNotACrash) {
  QpProblem p(2, 0, 0);
  p.H << 1, 0, 0, -1;
  QpSolver s;
  const auto& r = s.solve(p);
  EXPECT_TRUE(r.status == QpStatus::NumericalFailure || r.status == QpStatus::DualInfeasible) << to_string(r.status);
  EXPECT_NE(r.message[0], '\0');
}

TEST(QpSolver, IterationCapIsHonoured) {
  std::mt19937 rng(8);
  QpProblem p = reference::random_feasible_qp(30, 30, 0, 1e4, rng);
  QpSettings set;
  set.max_iterations = 2;
  QpSolver s;
  const auto& r = s.solve(p, set);
  EXPECT_EQ(r.status, QpStatus::IterationLimit);
  EXPECT_EQ(r.iterations, 2);
  EXPECT_TRUE(s.x().allFinite());
}

TEST(QpSolver, WarmStartFromANearbySolutionReducesIterations) {
  std::mt19937 rng(9);
  std::normal_distribution<double> g(0.0, 1.0);
  int cold_total = 0, warm_total = 0;
  for (int trial = 0; trial < 10; ++trial) {
    QpProblem p = reference::random_feasible_qp(40, 40, 0, 100.0, rng);
    QpSolver warm;
    ASSERT_EQ(warm.solve(p).status, QpStatus::Optimal);
    // The next MPC sample: a slightly different linear term and bounds.
    for (int i = 0; i < 40; ++i) p.f[i] += 0.02 * g(rng);
    QpSolver cold;
    ASSERT_EQ(cold.solve(p).status, QpStatus::Optimal);
    ASSERT_EQ(warm.solve(p, {}, true).status, QpStatus::Optimal) << warm.result().message.data();
    EXPECT_TRUE(warm.result().warm_started);
    EXPECT_LT((warm.x() - cold.x()).norm(), 1e-4 * std::max(1.0, cold.x().norm()));
    expect_kkt(p, warm, 1e-6);
    cold_total += cold.result().iterations;
    warm_total += warm.result().iterations;
  }
  EXPECT_LT(warm_total, cold_total) << "warm " << warm_total << " vs cold " << cold_total;
  RecordProperty("iterations_cold", cold_total);
  RecordProperty("iterations_warm", warm_total);
  std::printf("warm start: %d iterations over 10 problems, cold: %d\n", warm_total, cold_total);
}

// The active-set phase of a warm-started solve (QpSettings::max_active_set_solves): over a sequence of nearby
// problems, like consecutive MPC samples, each warm solve matches the brute-force enumeration of the active
// sets (a second method) and meets the KKT conditions checked independently; the phase is actually taken on
// most of them, and a solve with it switched off (the interior point alone) reaches the same point.
TEST(QpSolver, ActiveSetWarmStartMatchesBruteForceOnNearbyProblems) {
  std::mt19937 rng(13);
  std::normal_distribution<double> g(0.0, 1.0);
  int taken = 0, total = 0;
  for (int seq = 0; seq < 8; ++seq) {
    QpProblem p = reference::random_feasible_qp(4, 5, 0, 30.0, rng);
    QpSolver warm;
    ASSERT_EQ(warm.solve(p).status, QpStatus::Optimal);
    // The interior point alone, warm-started along the same sequence: with max_active_set_solves = 0 it must never
    // take the active-set phase.
    QpSettings ipm_only = tight();
    ipm_only.max_active_set_solves = 0;
    QpSolver ipm;
    ASSERT_EQ(ipm.solve(p, ipm_only).status, QpStatus::Optimal);
    for (int k = 0; k < 10; ++k, ++total) {
      for (int i = 0; i < 4; ++i) p.f[i] += 0.05 * g(rng);  // the next sample: the linear term moves
      ASSERT_EQ(warm.solve(p, tight(), true).status, QpStatus::Optimal) << warm.result().message.data();
      expect_kkt(p, warm, 1e-8);
      const auto ref = reference::brute_force_qp(p);
      ASSERT_TRUE(ref.has_value());
      EXPECT_LT((warm.x() - *ref).lpNorm<Eigen::Infinity>(), 1e-7) << "sequence " << seq << " sample " << k;
      ASSERT_EQ(ipm.solve(p, ipm_only, true).status, QpStatus::Optimal);
      EXPECT_FALSE(ipm.result().active_set);
      EXPECT_LT((warm.x() - ipm.x()).lpNorm<Eigen::Infinity>(), 1e-7);
      if (warm.result().active_set) {
        ++taken;
        EXPECT_EQ(warm.result().iterations, warm.result().active_set_solves);
        // An exact vertex: the multipliers of the inactive sides are exactly zero.
        const Eigen::VectorXd Ax = p.A * warm.x(), lam = warm.lambda();
        for (int i = 0; i < 5; ++i) {
          const bool inactive = Ax[i] < p.ub[i] - 1e-6 && Ax[i] > p.lb[i] + 1e-6;
          if (inactive) {
            EXPECT_EQ(lam[i], 0.0) << "row " << i;
          }
        }
      }
    }
  }
  EXPECT_GT(taken, total / 2) << taken << " of " << total;
  std::printf("active-set phase taken on %d of %d warm solves\n", taken, total);
}

// A warm point whose active set is far from the new problem's (the linear term flipped) needs more active-set
// steps than allowed: the solve falls back to the interior point from the same warm point and is still optimal;
// the equality QPs tried are counted in the iterations. A semidefinite problem whose warm point leaves a
// zero-curvature variable free (neither of its sides in the working set) is optimal too, by either path.
TEST(QpSolver, ActiveSetPhaseFallsBackToTheInteriorPoint) {
  std::mt19937 rng(14);
  QpProblem p = reference::random_feasible_qp(30, 30, 0, 100.0, rng);
  QpSolver s;
  ASSERT_EQ(s.solve(p).status, QpStatus::Optimal);
  p.f = -p.f * 50.0;
  QpSettings one;
  one.max_active_set_solves = 1;
  ASSERT_EQ(s.solve(p, one, true).status, QpStatus::Optimal) << s.result().message.data();
  EXPECT_FALSE(s.result().active_set);
  EXPECT_EQ(s.result().active_set_solves, 1);
  EXPECT_GT(s.result().iterations, 1);
  expect_kkt(p, s, 1e-6);
  QpSolver cold;
  ASSERT_EQ(cold.solve(p).status, QpStatus::Optimal);
  EXPECT_LT((s.x() - cold.x()).lpNorm<Eigen::Infinity>(), 1e-5 * std::max(1.0, cold.x().lpNorm<Eigen::Infinity>()));

  // min e + (x − 2)² s.t. x − e ≤ 1, e ≥ 0 (an EMPC slack e with no quadratic cost); warm point: nothing active.
  QpProblem q(2, 0, 1);
  q.H << 2, 0, 0, 0;
  q.f << -4, 1;
  q.A << 1, -1;
  q.ub << 1;
  q.xlb << -kInf, 0;
  QpSolver t;
  t.resize(2, 0, 1);
  t.set_warm_start(Eigen::Vector2d(0.0, 5.0), Eigen::VectorXd(), Eigen::VectorXd::Zero(1), Eigen::Vector2d::Zero());
  ASSERT_EQ(t.solve(q, tight(), true).status, QpStatus::Optimal) << t.result().message.data();
  EXPECT_NEAR(t.x()[0], 1.5, 1e-8);  // 2(x − 2) + λ = 0, 1 − λ = 0 ⇒ x = 1.5, e = 0.5
  EXPECT_NEAR(t.x()[1], 0.5, 1e-8);
  expect_kkt(q, t, 1e-8);
}

// The rank-one kernels against a direct factorisation (Eigen's LLT) of the updated / downdated matrix: random
// SPD matrices of the MPC sizes and the solver's scales (a ρ-weighted row 10⁵ above H), vectors with leading
// zeros (first > 0), the zero vector, and downdates to a singular or indefinite matrix, which must be refused.
Eigen::MatrixXd random_spd(int n, double cond, std::mt19937& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::MatrixXd q = Eigen::MatrixXd::NullaryExpr(n, n, [&]() { return g(rng); });
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(q);
  const Eigen::MatrixXd Q = qr.householderQ();
  Eigen::VectorXd d(n);
  for (int i = 0; i < n; ++i) d[i] = std::pow(cond, n > 1 ? double(i) / (n - 1) : 0.0);
  return Q * d.asDiagonal() * Q.transpose();
}

// L (lower triangle of a column-major n × n buffer) and its inverse diagonal from our in-place kernel.
struct Factor {
  Eigen::MatrixXd L;
  Eigen::VectorXd inv_diag;
};
Factor factor_of(const Eigen::MatrixXd& a) {
  Factor f{a, Eigen::VectorXd::Zero(a.rows())};
  EXPECT_TRUE(detail::cholesky_lower_in_place(f.L.data(), int(a.rows()), f.inv_diag.data()));
  return f;
}

// Backward: |L Lᵀ − a| ≤ tol·|a| (entries); forward, where a is well conditioned (forward_tol > 0): |L − L_ref|
// relative to |L_ref| against Eigen's LLT (both lower with a positive diagonal: the factor is unique); the inverse
// diagonal is the reciprocal of the diagonal.
void expect_factor_of(const Factor& f, const Eigen::MatrixXd& a, double tol, double forward_tol, const char* what) {
  const Eigen::MatrixXd L = f.L.triangularView<Eigen::Lower>();
  EXPECT_LT((L * L.transpose() - a).lpNorm<Eigen::Infinity>(), tol * a.cwiseAbs().maxCoeff()) << what;
  for (int i = 0; i < a.rows(); ++i) EXPECT_NEAR(f.inv_diag[i] * L(i, i), 1.0, 1e-15) << what << " diagonal " << i;
  if (forward_tol > 0) {
    Eigen::LLT<Eigen::MatrixXd> ref(a);
    ASSERT_EQ(ref.info(), Eigen::Success) << what;
    const Eigen::MatrixXd Lref = ref.matrixL();
    EXPECT_LT((L - Lref).lpNorm<Eigen::Infinity>(), forward_tol * Lref.lpNorm<Eigen::Infinity>()) << what;
  }
}

TEST(QpCholesky, RankOneUpdateAndDowndateMatchADirectFactorisation) {
  std::mt19937 rng(31);
  std::normal_distribution<double> g(0.0, 1.0);
  for (int n : {1, 2, 5, 20, 40}) {
    for (int trial = 0; trial < 6; ++trial) {
      const Eigen::MatrixXd a = random_spd(n, trial % 2 ? 1e4 : 10.0, rng);
      // The solver's weights: √ρ·a_i with ρ = 10⁵·‖H‖/‖a_i‖², the row's first non-zero at `first`.
      const int first = trial < 3 ? 0 : std::min(n - 1, trial);
      Eigen::VectorXd w = Eigen::VectorXd::Zero(n);
      for (int i = first; i < n; ++i) w[i] = g(rng);
      w *= std::sqrt(1e5 * a.cwiseAbs().maxCoeff()) / w.norm();
      const Eigen::MatrixXd b = a + w * w.transpose();
      Factor f = factor_of(a);
      Eigen::VectorXd v = w;
      ASSERT_TRUE(detail::cholesky_rank_one_in_place(f.L.data(), f.inv_diag.data(), n, v.data(), first, 1.0, 1e-10));
      // b's condition number: up to 10⁹ at cond(a) = 10⁴ (the ρ-weighted row), so the forward check only at 10.
      expect_factor_of(f, b, 1e-14 * n, trial % 2 ? 0.0 : 1e-11, "update");
      // Back down: the factor of a again, to the accuracy a fresh factorisation of b carries (its ρ scale).
      v = w;
      ASSERT_TRUE(detail::cholesky_rank_one_in_place(f.L.data(), f.inv_diag.data(), n, v.data(), first, -1.0, 1e-10));
      const Eigen::MatrixXd L = f.L.triangularView<Eigen::Lower>();
      EXPECT_LT((L * L.transpose() - a).lpNorm<Eigen::Infinity>(), 1e-14 * n * b.cwiseAbs().maxCoeff())
          << "n " << n << " trial " << trial;
      // A downdate from the factor of b itself (not from an updated one).
      Factor fb = factor_of(b);
      v = w;
      ASSERT_TRUE(detail::cholesky_rank_one_in_place(fb.L.data(), fb.inv_diag.data(), n, v.data(), first, -1.0, 1e-10));
      const Eigen::MatrixXd Lb = fb.L.triangularView<Eigen::Lower>();
      EXPECT_LT((Lb * Lb.transpose() - a).lpNorm<Eigen::Infinity>(), 1e-14 * n * b.cwiseAbs().maxCoeff());
      // And the solve with the updated factor solves b.
      const Eigen::VectorXd rhs = Eigen::VectorXd::NullaryExpr(n, [&]() { return g(rng); });
      Factor fu = factor_of(a);
      v = w;
      ASSERT_TRUE(detail::cholesky_rank_one_in_place(fu.L.data(), fu.inv_diag.data(), n, v.data(), first, 1.0, 1e-10));
      Eigen::VectorXd x = rhs;
      detail::cholesky_solve_in_place(fu.L.data(), fu.inv_diag.data(), n, x.data());
      EXPECT_LT((b * x - rhs).norm(), 1e-9 * rhs.norm() * std::max(1.0, b.norm() * x.norm() / rhs.norm()));
    }
  }
}

TEST(QpCholesky, DegenerateRankOneCases) {
  std::mt19937 rng(32);
  std::normal_distribution<double> g(0.0, 1.0);
  const int n = 8;
  const Eigen::MatrixXd a = random_spd(n, 100.0, rng);
  // The zero vector changes nothing, bit for bit.
  Factor f = factor_of(a);
  const Factor f0 = f;
  Eigen::VectorXd z = Eigen::VectorXd::Zero(n);
  ASSERT_TRUE(detail::cholesky_rank_one_in_place(f.L.data(), f.inv_diag.data(), n, z.data(), 0, -1.0, 1e-10));
  EXPECT_EQ(f.L.triangularView<Eigen::Lower>().toDenseMatrix(), f0.L.triangularView<Eigen::Lower>().toDenseMatrix());
  EXPECT_EQ(f.inv_diag, f0.inv_diag);
  // A unit vector at the last index (a bound): only the last column changes.
  Eigen::VectorXd e = Eigen::VectorXd::Zero(n);
  e[n - 1] = 3.0;
  ASSERT_TRUE(detail::cholesky_rank_one_in_place(f.L.data(), f.inv_diag.data(), n, e.data(), n - 1, 1.0, 1e-10));
  Eigen::MatrixXd b = a;
  b(n - 1, n - 1) += 9.0;
  expect_factor_of(f, b, 1e-14, 1e-13, "bound");
  EXPECT_EQ(f.L.leftCols(n - 1).triangularView<Eigen::Lower>().toDenseMatrix(),
            f0.L.leftCols(n - 1).triangularView<Eigen::Lower>().toDenseMatrix());
  // Downdate to a singular matrix: c = a with one direction removed exactly (c = P a P, P a projector), c + w wᵀ
  // positive definite; removing w again must be refused, not return a factor of a numerically singular matrix.
  Eigen::VectorXd u = Eigen::VectorXd::NullaryExpr(n, [&]() { return g(rng); });
  u.normalize();
  const Eigen::MatrixXd P = Eigen::MatrixXd::Identity(n, n) - u * u.transpose();
  const Eigen::MatrixXd c = P * a * P;
  const Eigen::VectorXd w = 20.0 * u;  // wᵀa⁻¹w ≥ 400/100 > 1: a − w wᵀ is indefinite
  Factor fc = factor_of(c + w * w.transpose());
  Eigen::VectorXd v = w;
  EXPECT_FALSE(detail::cholesky_rank_one_in_place(fc.L.data(), fc.inv_diag.data(), n, v.data(), 0, -1.0, 1e-10));
  // An indefinite result (a − w wᵀ: remove twice what was added) is refused too.
  Factor fi = factor_of(a + w * w.transpose());
  v = std::sqrt(2.0) * w;
  EXPECT_FALSE(detail::cholesky_rank_one_in_place(fi.L.data(), fi.inv_diag.data(), n, v.data(), 0, -1.0, 1e-10));
  // n = 1: the scalar case, exactly sqrt(a² ± w²).
  double l = 2.0, inv = 0.5, w1 = 1.5;
  ASSERT_TRUE(detail::cholesky_rank_one_in_place(&l, &inv, 1, &w1, 0, 1.0, 1e-10));
  EXPECT_DOUBLE_EQ(l, 2.5);
  EXPECT_DOUBLE_EQ(inv, 0.4);
}

// The active-set phase on rank-one updates of its factor against the same phase refactorising every working set
// (max_rank_one_changes = 0) and a brute-force enumeration, along sequences of nearby problems: the same status, the
// same solution to the KKT tolerance, and the updates actually taken.
TEST(QpSolver, RankOneUpdatedActiveSetMatchesRefactorising) {
  std::mt19937 rng(33);
  std::normal_distribution<double> g(0.0, 1.0);
  int updates = 0, active = 0, total = 0, as_upd = 0, as_ref = 0;
  for (int seq = 0; seq < 6; ++seq) {
    const bool small = seq < 3;
    QpProblem p = reference::random_feasible_qp(small ? 4 : 24, small ? 5 : 30, 0, 100.0, rng);
    // The MPC-sized ones at the default tolerances (the interior point of a fallback does not reach 10⁻¹¹ on them).
    const QpSettings updating = small ? tight() : QpSettings{};
    QpSettings refactor = updating;
    refactor.max_rank_one_changes = 0;
    QpSolver upd, ref;
    ASSERT_EQ(upd.solve(p, updating).status, QpStatus::Optimal);
    ASSERT_EQ(ref.solve(p, refactor).status, QpStatus::Optimal);
    for (int k = 0; k < 12; ++k, ++total) {
      for (int i = 0; i < p.f.size(); ++i) p.f[i] += 0.1 * g(rng);
      const QpResult& ru = upd.solve(p, updating, true);
      ASSERT_EQ(ru.status, QpStatus::Optimal) << ru.message.data() << " sequence " << seq << " sample " << k;
      const QpResult& rr = ref.solve(p, refactor, true);
      ASSERT_EQ(rr.status, QpStatus::Optimal) << rr.message.data() << " sequence " << seq << " sample " << k;
      EXPECT_EQ(rr.factor_updates, 0);
      updates += ru.factor_updates;
      active += ru.active_set;
      // The same working sets: an updated factor that failed the final test would take one equality QP more.
      as_upd += ru.active_set_solves;
      as_ref += rr.active_set_solves;
      expect_kkt(p, upd, 1e-8);
      const double scale = std::max(1.0, ref.x().lpNorm<Eigen::Infinity>());
      EXPECT_LT((upd.x() - ref.x()).lpNorm<Eigen::Infinity>(), 1e-7 * scale) << "sequence " << seq << " sample " << k;
      if (small) {
        const auto bf = reference::brute_force_qp(p);
        ASSERT_TRUE(bf.has_value());
        EXPECT_LT((upd.x() - *bf).lpNorm<Eigen::Infinity>(), 1e-7 * scale);
      }
    }
  }
  EXPECT_GT(updates, 0);
  EXPECT_GT(active, total / 2);
  EXPECT_LE(as_upd, as_ref + total / 20) << "equality QPs with updates " << as_upd << ", refactorising " << as_ref;
  std::printf("%d rank-one updates over %d warm solves (%d by the active set)\n", updates, total, active);
}

TEST(QpSolver, SparseAndDenseNewtonAssemblyAgree) {
  std::mt19937 rng(12);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  QpSettings dense, sparse;
  dense.sparse_row_density = 0.0;   // never sparse
  sparse.sparse_row_density = 1.1;  // always sparse
  for (int trial = 0; trial < 10; ++trial) {
    QpProblem p = reference::random_feasible_qp(30, 40, trial % 2 ? 3 : 0, 100.0, rng);
    for (int i = 0; i < 40; ++i)  // sparsify while keeping the problem feasible: widen the band of each row
      for (int j = 0; j < 30; ++j)
        if (u(rng) < 0.75) p.A(i, j) = 0.0;
    for (int i = 0; i < 40; ++i) {
      if (std::isfinite(p.ub[i])) p.ub[i] += 10.0;
      if (std::isfinite(p.lb[i])) p.lb[i] -= 10.0;
    }
    QpSolver a, b;
    ASSERT_EQ(a.solve(p, dense).status, QpStatus::Optimal) << a.result().message.data();
    ASSERT_EQ(b.solve(p, sparse).status, QpStatus::Optimal) << b.result().message.data();
    EXPECT_EQ(a.result().iterations, b.result().iterations);
    EXPECT_LT((a.x() - b.x()).lpNorm<Eigen::Infinity>(), 1e-9 * std::max(1.0, a.x().lpNorm<Eigen::Infinity>()));
    expect_kkt(p, b, 1e-6);
    // And the sparse path allocates nothing either.
    const std::size_t before = test::allocation_count();
    b.solve(p, sparse, true);
    EXPECT_EQ(test::allocation_count() - before, 0u);
  }
}

// Rows that are nested prefix chains, as the MPCs build them (row j = the prefix sums up to sample j), two
// chains interleaved like the airpath's two actuators, plus rows that are no chain: the chain assembly of
// the Newton matrix (one v v' per chain) against the dense rank update, and the KKT conditions.
TEST(QpSolver, NestedRowChainsAssembleAsTheDenseUpdate) {
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  QpSettings dense, sparse;
  dense.sparse_row_density = 0.0;
  sparse.sparse_row_density = 1.1;
  const int N = 8, n = 3 * N;
  for (int trial = 0; trial < 6; ++trial) {
    QpProblem p = reference::random_feasible_qp(n, 4 * N, 0, 100.0, rng);
    p.A.setZero();
    const Eigen::Vector3d c0(u(rng), u(rng), u(rng)), c1(u(rng), 0.0, u(rng));
    for (int j = 0; j < N; ++j) {
      for (int i = 0; i <= j; ++i) {
        p.A.block<1, 3>(2 * j, 3 * i) = c0.transpose();      // chain 0 on the even rows
        p.A.block<1, 3>(2 * j + 1, 3 * i) = c1.transpose();  // chain 1 on the odd rows
      }
      for (int i = 0; i < 3; ++i) p.A(2 * N + j, 3 * ((j + i) % N) + i) = u(rng);  // no chain
      p.A(3 * N + j, 3 * j) = 1.0;
      if (j > 0) p.A(3 * N + j, 3 * (j - 1)) = -1.0;  // rate rows: no chain either
    }
    const Eigen::VectorXd x0 = Eigen::VectorXd::NullaryExpr(n, [&] { return u(rng); });
    const Eigen::VectorXd ax = p.A * x0;
    for (int r = 0; r < 4 * N; ++r) {  // feasible at x0, some rows one-sided, some tight
      p.lb[r] = (r % 3 == 0) ? -std::numeric_limits<double>::infinity() : ax[r] - 0.2;
      p.ub[r] = ax[r] + (r % 5 == 0 ? 0.0 : 0.3);
    }
    p.xlb.setConstant(-std::numeric_limits<double>::infinity());
    p.xub.setConstant(std::numeric_limits<double>::infinity());
    QpSolver a, b;
    ASSERT_EQ(a.solve(p, dense).status, QpStatus::Optimal) << a.result().message.data();
    ASSERT_EQ(b.solve(p, sparse).status, QpStatus::Optimal) << b.result().message.data();
    EXPECT_LT((a.x() - b.x()).lpNorm<Eigen::Infinity>(), 1e-7 * std::max(1.0, a.x().lpNorm<Eigen::Infinity>()))
        << "trial " << trial;
    // A wrong Newton matrix would still converge (to the same point) but along other steps.
    EXPECT_EQ(a.result().iterations, b.result().iterations) << "trial " << trial;
    expect_kkt(p, b, 1e-6);
  }
}

TEST(QpSolver, NoHeapAllocationOnceSized) {
  std::mt19937 rng(10);
  QpProblem p = reference::random_feasible_qp(40, 40, 3, 100.0, rng);
  QpSolver s;
  ASSERT_EQ(s.solve(p).status, QpStatus::Optimal);
  const std::size_t before = test::allocation_count();
  const auto& r = s.solve(p, {}, true);
  const auto& r2 = s.solve(p, {}, false);
  const std::size_t after = test::allocation_count();
  EXPECT_EQ(r.status, QpStatus::Optimal);
  EXPECT_EQ(r2.status, QpStatus::Optimal);
  EXPECT_EQ(after - before, 0u);
}

// factor_updates counts the rank-one changes of factors that were kept. Here one warm step's working set adds the
// row x <= 1 and drops the bound y >= 0 of a variable with curvature 1e-6: the addition goes in first, then the
// downdate leaves 1e-6 / (1e5 + 1e-6) of its pivot's square (below 1e-10) and is refused, so the whole update is
// discarded and the factor assembled afresh: no update was kept (the count had said 1).
TEST(QpSolver, FactorUpdatesCountOnlyTheKeptUpdates) {
  QpProblem p(2, 0, 1);
  p.H(0, 0) = 1.0;
  p.H(1, 1) = 1e-6;
  p.A(0, 0) = 1.0;
  p.ub[0] = 1.0;
  p.xlb[1] = 0.0;
  p.f << 0.0, 1e-3;  // optimum x = 0, y = 0 on its bound (multiplier 1e-3), the row inactive
  QpSolver s;
  ASSERT_EQ(s.solve(p).status, QpStatus::Optimal);
  EXPECT_NEAR(s.x()[1], 0.0, 1e-4);  // the interior point, to its tolerance
  p.f << -5.0, -1e-3;  // optimum x = 1 on the row, y = 1000 off its bound
  const QpResult& r = s.solve(p, QpSettings{}, true);
  ASSERT_EQ(r.status, QpStatus::Optimal) << r.message.data();
  EXPECT_TRUE(r.active_set);
  EXPECT_NEAR(s.x()[0], 1.0, 1e-7);
  EXPECT_NEAR(s.x()[1], 1000.0, 1e-4);
  EXPECT_EQ(r.factor_updates, 0);
  EXPECT_GE(r.active_set_solves, 2);  // the bound's working set, then the row's on a fresh factor
}

}  // namespace
}  // namespace dieselmpc::hierarchicalmpc
