#pragma once
// A dense convex quadratic programme
//   minimise ½ xᵀHx + fᵀx
//   subject to Aeq x = beq,  lb ≤ A x ≤ ub,  xlb ≤ x ≤ xub.
// Infinite bounds (±inf) mean "no bound"; a row of A with both bounds infinite is ignored.
#include <Eigen/Dense>

namespace dieselmpc::hierarchicalmpc {

struct QpProblem {
  Eigen::MatrixXd H;    // n × n, symmetric positive semidefinite
  Eigen::VectorXd f;    // n
  Eigen::MatrixXd Aeq;  // meq × n
  Eigen::VectorXd beq;  // meq
  Eigen::MatrixXd A;    // m × n
  Eigen::VectorXd lb;   // m (may hold -inf)
  Eigen::VectorXd ub;   // m (may hold +inf)
  Eigen::VectorXd xlb;  // n (may hold -inf)
  Eigen::VectorXd xub;  // n (may hold +inf)

  QpProblem() = default;
  QpProblem(int n, int meq, int m) { resize(n, meq, m); }

  // Sizes every member and clears it: H, f, A, Aeq, beq zero, all bounds infinite.
  void resize(int n, int meq, int m);

  int num_variables() const { return static_cast<int>(f.size()); }
  int num_equalities() const { return static_cast<int>(beq.size()); }
  int num_inequalities() const { return static_cast<int>(lb.size()); }

  double objective(const Eigen::VectorXd& x) const { return 0.5 * x.dot(H * x) + f.dot(x); }
};

}  // namespace dieselmpc::hierarchicalmpc
