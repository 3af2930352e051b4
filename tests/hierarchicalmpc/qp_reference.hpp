#pragma once
// Independent references for the QP solver tests: a KKT checker that uses only the problem data and the
// returned primal/dual point, a brute-force active-set enumeration, and NLopt's SLSQP.
#include <Eigen/Dense>
#include <optional>
#include <random>

#include "dieselmpc/hierarchicalmpc/qp_problem.hpp"

namespace dieselmpc::hierarchicalmpc::test {

struct KktCheck {
  double stationarity = 0, primal = 0, dual_sign = 0, complementarity = 0;
};

// Residuals of the KKT conditions of p at (x, y, λ, μ), sign convention of QpSolver:
// λ > 0 on an active upper side, λ < 0 on an active lower side; same for μ (bounds).
KktCheck check_kkt(const QpProblem& p, const Eigen::VectorXd& x, const Eigen::VectorXd& y,
                   const Eigen::VectorXd& lambda, const Eigen::VectorXd& mu);

// Enumerates every assignment (inactive / lower active / upper active) of the rows of A and of the bounds,
// solves the equality-constrained QP for each and returns the best KKT point; for strictly convex problems
// with up to ~10 rows plus bounds. std::nullopt if none is feasible.
std::optional<Eigen::VectorXd> brute_force_qp(const QpProblem& p);

// NLopt SLSQP from x0 (no equality rows supported here); returns x or nullopt on NLopt failure.
std::optional<Eigen::VectorXd> nlopt_qp(const QpProblem& p, const Eigen::VectorXd& x0);

// Random strictly convex H with the given condition number (eigenvalues log-spaced between 1 and 1/cond).
Eigen::MatrixXd random_spd(int n, double cond, std::mt19937& rng);

// Random feasible problem: general rows and bounds built around a random interior point.
QpProblem random_feasible_qp(int n, int m, int meq, double cond, std::mt19937& rng, bool bounds = true);

}  // namespace dieselmpc::hierarchicalmpc::test
