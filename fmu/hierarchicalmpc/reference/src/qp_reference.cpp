#include "dieselmpc/hierarchicalmpc/reference/qp_reference.hpp"

#include <nlopt.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace dieselmpc::hierarchicalmpc::reference {

KktCheck check_kkt(const QpProblem& p, const Eigen::VectorXd& x, const Eigen::VectorXd& y,
                   const Eigen::VectorXd& lambda, const Eigen::VectorXd& mu) {
  KktCheck k;
  Eigen::VectorXd g = p.H * x + p.f + p.A.transpose() * lambda + mu;
  if (p.beq.size()) g += p.Aeq.transpose() * y;
  k.stationarity = g.lpNorm<Eigen::Infinity>();
  if (p.beq.size()) k.primal = (p.Aeq * x - p.beq).lpNorm<Eigen::Infinity>();
  const Eigen::VectorXd ax = p.A * x;
  auto side = [&](double v, double lo, double hi, double mult) {
    k.primal = std::max({k.primal, v - hi, lo - v});
    // An upper-side multiplier must be ≥ 0 and vanish unless v = hi; lower side likewise with ≤ 0.
    if (mult > 0) {
      if (!std::isfinite(hi)) k.dual_sign = std::max(k.dual_sign, mult);
      else k.complementarity = std::max(k.complementarity, std::abs(mult * (hi - v)));
    } else if (mult < 0) {
      if (!std::isfinite(lo)) k.dual_sign = std::max(k.dual_sign, -mult);
      else k.complementarity = std::max(k.complementarity, std::abs(mult * (v - lo)));
    }
  };
  for (Eigen::Index i = 0; i < ax.size(); ++i) side(ax[i], p.lb[i], p.ub[i], lambda[i]);
  for (Eigen::Index i = 0; i < x.size(); ++i) side(x[i], p.xlb[i], p.xub[i], mu[i]);
  return k;
}

std::optional<Eigen::VectorXd> brute_force_qp(const QpProblem& p) {
  const int n = p.num_variables(), m = p.num_inequalities(), meq = p.num_equalities();
  const int rows = m + n;
  long combos = 1;
  for (int i = 0; i < rows; ++i) combos *= 3;
  std::optional<Eigen::VectorXd> best;
  double best_obj = std::numeric_limits<double>::infinity();
  std::vector<int> state(rows);
  for (long c = 0; c < combos; ++c) {
    long v = c;
    int active = 0;
    bool skip = false;
    for (int i = 0; i < rows; ++i) {
      state[i] = int(v % 3);
      v /= 3;
      if (state[i] == 0) continue;
      const double bound = i < m ? (state[i] == 1 ? p.lb[i] : p.ub[i]) : (state[i] == 1 ? p.xlb[i - m] : p.xub[i - m]);
      if (!std::isfinite(bound)) skip = true;
      ++active;
    }
    if (skip || active + meq > n) continue;
    const int k = meq + active;
    Eigen::MatrixXd K = Eigen::MatrixXd::Zero(n + k, n + k);
    Eigen::VectorXd r = Eigen::VectorXd::Zero(n + k);
    K.topLeftCorner(n, n) = p.H;
    r.head(n) = -p.f;
    int row = 0;
    for (int e = 0; e < meq; ++e, ++row) {
      K.block(n + row, 0, 1, n) = p.Aeq.row(e);
      K.block(0, n + row, n, 1) = p.Aeq.row(e).transpose();
      r[n + row] = p.beq[e];
    }
    for (int i = 0; i < rows; ++i) {
      if (state[i] == 0) continue;
      Eigen::RowVectorXd a = Eigen::RowVectorXd::Zero(n);
      double b;
      if (i < m) {
        a = p.A.row(i);
        b = state[i] == 1 ? p.lb[i] : p.ub[i];
      } else {
        a[i - m] = 1.0;
        b = state[i] == 1 ? p.xlb[i - m] : p.xub[i - m];
      }
      K.block(n + row, 0, 1, n) = a;
      K.block(0, n + row, n, 1) = a.transpose();
      r[n + row] = b;
      ++row;
    }
    Eigen::FullPivLU<Eigen::MatrixXd> lu(K);
    if (lu.rank() < n + k) continue;
    const Eigen::VectorXd sol = lu.solve(r);
    const Eigen::VectorXd x = sol.head(n);
    // Multipliers of "a x = b" rows: stationarity Hx + f + Kᵀν = 0 → ν = sol.tail (sign per row below).
    bool ok = true;
    const Eigen::VectorXd ax = p.A * x;
    for (int i = 0; i < m && ok; ++i) ok = ax[i] <= p.ub[i] + 1e-9 && ax[i] >= p.lb[i] - 1e-9;
    for (int i = 0; i < n && ok; ++i) ok = x[i] <= p.xub[i] + 1e-9 && x[i] >= p.xlb[i] - 1e-9;
    row = meq;
    for (int i = 0; i < rows && ok; ++i) {
      if (state[i] == 0) continue;
      // Lagrangian ½xᵀHx + fᵀx − νᵀ(...)? K uses +aᵀν in the first block row with rhs −f, so
      // Hx + f + aᵀ(−ν_sol)… : sol.tail solves Hx + aᵀν = −f, i.e. ν is the multiplier with + sign.
      const double nu = sol[n + row];
      if (state[i] == 2 && nu < -1e-9) ok = false;  // upper side needs ν ≥ 0
      if (state[i] == 1 && nu > 1e-9) ok = false;   // lower side needs ν ≤ 0
      ++row;
    }
    if (!ok) continue;
    const double obj = p.objective(x);
    if (obj < best_obj) {
      best_obj = obj;
      best = x;
    }
  }
  return best;
}

namespace {
struct NloptData {
  const QpProblem* p;
};
double nlopt_objective(unsigned n, const double* x, double* grad, void* data) {
  const QpProblem& p = *static_cast<NloptData*>(data)->p;
  Eigen::Map<const Eigen::VectorXd> xv(x, n);
  const Eigen::VectorXd g = p.H * xv + p.f;
  if (grad) Eigen::Map<Eigen::VectorXd>(grad, n) = g;
  return 0.5 * xv.dot(p.H * xv) + p.f.dot(xv);
}
void nlopt_constraints(unsigned mc, double* result, unsigned n, const double* x, double* grad, void* data) {
  const QpProblem& p = *static_cast<NloptData*>(data)->p;
  Eigen::Map<const Eigen::VectorXd> xv(x, n);
  const Eigen::VectorXd ax = p.A * xv;
  unsigned k = 0;
  for (int i = 0; i < p.num_inequalities(); ++i) {
    if (std::isfinite(p.ub[i])) {
      result[k] = ax[i] - p.ub[i];
      if (grad) for (unsigned j = 0; j < n; ++j) grad[k * n + j] = p.A(i, j);
      ++k;
    }
    if (std::isfinite(p.lb[i])) {
      result[k] = p.lb[i] - ax[i];
      if (grad) for (unsigned j = 0; j < n; ++j) grad[k * n + j] = -p.A(i, j);
      ++k;
    }
  }
}
}  // namespace

std::optional<Eigen::VectorXd> nlopt_qp(const QpProblem& p, const Eigen::VectorXd& x0) {
  const unsigned n = unsigned(p.num_variables());
  nlopt_opt opt = nlopt_create(NLOPT_LD_SLSQP, n);
  NloptData data{&p};
  nlopt_set_min_objective(opt, nlopt_objective, &data);
  std::vector<double> lo(n), hi(n);
  for (unsigned i = 0; i < n; ++i) {
    lo[i] = std::isfinite(p.xlb[i]) ? p.xlb[i] : -HUGE_VAL;
    hi[i] = std::isfinite(p.xub[i]) ? p.xub[i] : HUGE_VAL;
  }
  nlopt_set_lower_bounds(opt, lo.data());
  nlopt_set_upper_bounds(opt, hi.data());
  unsigned mc = 0;
  for (int i = 0; i < p.num_inequalities(); ++i) mc += std::isfinite(p.ub[i]) + std::isfinite(p.lb[i]);
  std::vector<double> tol(mc, 1e-10);
  if (mc) nlopt_add_inequality_mconstraint(opt, mc, nlopt_constraints, &data, tol.data());
  nlopt_set_xtol_rel(opt, 1e-12);
  nlopt_set_ftol_rel(opt, 1e-14);
  nlopt_set_maxeval(opt, 5000);
  std::vector<double> x(x0.data(), x0.data() + n);
  for (unsigned i = 0; i < n; ++i) x[i] = std::clamp(x[i], lo[i], hi[i]);
  double f = 0;
  const nlopt_result r = nlopt_optimize(opt, x.data(), &f);
  nlopt_destroy(opt);
  if (r < 0) return std::nullopt;
  return Eigen::Map<Eigen::VectorXd>(x.data(), n);
}

Eigen::MatrixXd random_spd(int n, double cond, std::mt19937& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::MatrixXd X(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) X(i, j) = g(rng);
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(X);
  const Eigen::MatrixXd Q = qr.householderQ();
  Eigen::VectorXd d(n);
  for (int i = 0; i < n; ++i) d[i] = std::pow(cond, -double(i) / std::max(1, n - 1));
  Eigen::MatrixXd H = Q * d.asDiagonal() * Q.transpose();
  return 0.5 * (H + H.transpose());
}

QpProblem random_feasible_qp(int n, int m, int meq, double cond, std::mt19937& rng, bool bounds) {
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  QpProblem p(n, meq, m);
  p.H = random_spd(n, cond, rng);
  for (int i = 0; i < n; ++i) p.f[i] = 3.0 * g(rng);
  Eigen::VectorXd x0(n);
  for (int i = 0; i < n; ++i) x0[i] = g(rng);
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < n; ++j) p.A(i, j) = g(rng);
  const Eigen::VectorXd ax = p.A * x0;
  for (int i = 0; i < m; ++i) {
    const double kind = u(rng);
    if (kind < 0.4) {
      p.lb[i] = ax[i] - 0.5 * u(rng);
      p.ub[i] = ax[i] + 0.5 * u(rng);
    } else if (kind < 0.7) {
      p.ub[i] = ax[i] + 0.3 * u(rng);
    } else {
      p.lb[i] = ax[i] - 0.3 * u(rng);
    }
  }
  for (int e = 0; e < meq; ++e)
    for (int j = 0; j < n; ++j) p.Aeq(e, j) = g(rng);
  if (meq) p.beq = p.Aeq * x0;
  if (bounds)
    for (int i = 0; i < n; ++i) {
      if (u(rng) < 0.5) p.xlb[i] = x0[i] - u(rng);
      if (u(rng) < 0.5) p.xub[i] = x0[i] + u(rng);
    }
  return p;
}

}  // namespace dieselmpc::hierarchicalmpc::reference
