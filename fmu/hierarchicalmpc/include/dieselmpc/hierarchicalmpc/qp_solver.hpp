#pragma once
// Dense primal-dual interior-point solver (Mehrotra predictor-corrector) for QpProblem.
//
// All working storage lives in the solver object: once it has been sized for (n, meq, m), a solve
// performs no heap allocation (an Eigen GEMM on these sizes uses its stack buffer). One solver object
// per thread; there is no shared or static mutable state. See docs/hierarchicalmpc.md for the design.
#include <array>
#include <vector>
#include <Eigen/Cholesky>
#include <Eigen/Dense>

#include "dieselmpc/hierarchicalmpc/qp_problem.hpp"

namespace dieselmpc::hierarchicalmpc {

enum class QpStatus {
  Optimal,           // KKT conditions met to the tolerances
  IterationLimit,    // max_iterations reached; x is the last iterate (KKT residual reported)
  PrimalInfeasible,  // a Farkas certificate (y, z) was found, or a bound pair is crossed
  DualInfeasible,    // a ray d with Hd = 0, Aeq d = 0, G d ≤ 0, fᵀd < 0 was found: unbounded below
  NumericalFailure,  // factorisation failed, step collapsed or a non-finite number appeared
  InvalidInput,      // sizes inconsistent, NaN/inf in the data, H not symmetric
};
const char* to_string(QpStatus status);

struct QpSettings {
  int max_iterations = 60;
  double tol_feasibility = 1e-8;    // relative primal residual
  double tol_stationarity = 1e-8;   // relative dual residual
  double tol_complementarity = 1e-8;  // sᵀz relative to max(1, |objective|)
  double tol_infeasibility = 1e-9;  // certificate residual (normalised)
  double tol_certificate_gap = 1e-6;  // required strict sign of the certificate's objective
  double regularization = 1e-10;    // primal/dual regularisation of the Newton matrix (relative)
  double step_fraction = 0.99;      // fraction of the step to the boundary
  // Aᵀ W A is accumulated row by row over the non-zeros when A's density is below this (MPC rows are
  // prefix sums and block-triangular: about a quarter dense), else by a dense rank-m update.
  double sparse_row_density = 0.35;
  // Warm-started solves first try the active set of the warm point (primal-dual active-set steps: solve the
  // equality QP of the guessed active constraints, add the violated ones, drop the wrong-signed multipliers)
  // and return its point only if it passes the same KKT test as the interior-point iterates; otherwise the
  // interior-point method runs from the warm point as without it. Up to this many equality QPs per solve
  // (0: interior point only). Problems with equality rows (Aeq) always take the interior-point path.
  // The EMPC takes 20 (EmpcParameters::qp).
  int max_active_set_solves = 5;
  // A working set that differs from the one last factorised in at most this many rows or bounds (added or
  // dropped) updates the Cholesky factor of H + Cᵀdiag(ρ)C by rank-one updates and downdates instead of
  // assembling and factorising it again (0: always refactorise). A downdate that cancels the pivot, or an
  // updated factor whose solution fails the final KKT test, refactorises.
  int max_rank_one_changes = 4;
};

// KKT residuals evaluated at the returned x and multipliers (infinity norms):
// stationarity ‖Hx + f + Aeqᵀy + Aᵀλ + μ‖, primal feasibility (largest violation of any constraint),
// dual feasibility (largest wrong-signed multiplier), complementarity (largest |multiplier × slack|).
struct KktResidual {
  double stationarity = 0;
  double primal_feasibility = 0;
  double dual_feasibility = 0;
  double complementarity = 0;
};

struct QpResult {
  QpStatus status = QpStatus::NumericalFailure;
  int iterations = 0;
  double objective = 0;
  KktResidual kkt;
  bool warm_started = false;
  int active_set_solves = 0;  // equality QPs of the active-set phase (counted in iterations too)
  // Rank-one updates/downdates of the equality QPs' factor instead of refactorising: the kept ones only (an update
  // discarded because a later downdate of the same working-set change was refused does not count).
  int factor_updates = 0;
  bool active_set = false;    // the returned point is the active-set phase's (an exact vertex of the active set)
  std::array<char, 192> message{};  // why, for any status other than Optimal (no allocation)
  bool ok() const { return status == QpStatus::Optimal; }
};

class QpSolver {
 public:
  QpSolver() = default;
  QpSolver(int n, int meq, int m) { resize(n, meq, m); }

  // Allocates the workspace for problems of this size. solve() calls it when sizes change.
  void resize(int n, int meq, int m);

  // Solves the problem. With warm_start, the iteration starts from the solver's current
  // x, y, λ, μ (the previous solution, or those given to set_warm_start) instead of a cold point.
  const QpResult& solve(const QpProblem& problem, const QpSettings& settings = {},
                        bool warm_start = false);

  // Starting point for the next warm-started solve. lambda: multipliers of lb ≤ Ax ≤ ub (positive when
  // the upper side is active, negative for the lower side); mu likewise for the bounds on x. Sizes must
  // match the workspace (call resize first).
  void set_warm_start(const Eigen::VectorXd& x, const Eigen::VectorXd& y,
                      const Eigen::VectorXd& lambda, const Eigen::VectorXd& mu);
  void set_warm_start_primal(const Eigen::VectorXd& x);  // multipliers kept from the last solve

  const QpResult& result() const { return result_; }
  const Eigen::VectorXd& x() const { return x_; }
  const Eigen::VectorXd& y() const { return y_; }
  Eigen::VectorXd lambda() const { return zu_ - zl_; }  // allocates; for diagnostics and tests
  Eigen::VectorXd mu() const { return zxu_ - zxl_; }
  // λ and μ into caller-sized vectors (no allocation when sizes match).
  void multipliers(Eigen::VectorXd& lambda, Eigen::VectorXd& mu) const {
    lambda = zu_ - zl_;
    mu = zxu_ - zxl_;
  }

  int num_variables() const { return n_; }
  int num_equalities() const { return meq_; }
  int num_inequalities() const { return m_; }

 private:
  bool validate(const QpProblem& p);
  void cold_start(const QpProblem& p, const QpSettings& s);
  void warm_point(const QpProblem& p);
  void residuals(const QpProblem& p);
  bool factor(const QpProblem& p, double reg);
  bool assemble_and_factor(const QpProblem& p, double reg);  // M = H + Aᵀ diag(wA_) A + diag(wX_) + reg I
  double primal_scale() const;
  bool converged(const QpProblem& p, const QpSettings& s, double& pres, double& pscale, double& dres,
                 double& dscale, double& gap) const;
  bool active_set_phase(const QpProblem& p, const QpSettings& s);
  bool solve_equality_qp(const QpProblem& p, const QpSettings& s);
  bool update_equality_factor(const QpSettings& s, double rho_H);
  void solve_newton(const QpProblem& p, bool corrector, double sigma_mu);
  // A·v and out += sign·Aᵀv, over the non-zeros when A is sparse (sparse_products_), else dense.
  void multiply_A(const QpProblem& p, const Eigen::VectorXd& v, Eigen::VectorXd& out) const;
  void add_At_times(const QpProblem& p, const Eigen::VectorXd& v, double sign, Eigen::VectorXd& out) const;
  void solve_M(Eigen::VectorXd& v) const;  // v ← M⁻¹v with the factor in M_
  double max_step() const;
  bool primal_infeasible(const QpProblem& p, const QpSettings& s, double relax);
  bool dual_infeasible(const QpProblem& p, const QpSettings& s);
  void finish(const QpProblem& p, QpStatus status);
  void set_message(const char* fmt, ...);

  int n_ = -1, meq_ = -1, m_ = -1;
  // Masks of finite constraint sides (1.0 = present, 0.0 = absent).
  Eigen::VectorXd mu_mask_, ml_mask_, mxu_mask_, mxl_mask_;
  int num_ineq_ = 0;  // number of finite sides
  int num_rows_ = 0;  // rows of A with at least one finite side, listed in rows_
  std::vector<int> rows_;
  int num_idle_rows_ = 0;  // the other rows (both sides infinite), listed in idle_rows_
  std::vector<int> idle_rows_;
  bool sparse_rows_ = false;     // accumulate Aᵀ W A over non-zeros (see QpSettings::sparse_row_density)
  bool sparse_products_ = false;  // A·v and Aᵀv over the non-zeros (same density rule, all rows)
  std::vector<int> nz_start_;    // CSR pattern of A, every row i: nz_col_[nz_start_[i] .. nz_start_[i+1])
  std::vector<int> nz_col_;
  std::vector<double> nz_val_;
  std::vector<double> row_norm2_;  // ‖a_i‖² of every row of A, over its non-zeros
  // Nested row chains for the assembly of Aᵀ W A (see solve()): the rows of chain c are
  // chain_rows_[chain_start_[c] .. chain_start_[c+1]); chain_of_, chain_last_: scratch of the detection.
  std::vector<int> chain_start_, chain_rows_, chain_of_, chain_last_;
  int num_chains_ = 0;
  std::vector<double> chain_weight_, chain_vw_;
  // Primal, equality multipliers, slacks and multipliers per side.
  Eigen::VectorXd x_, y_;
  Eigen::VectorXd su_, zu_, sl_, zl_, sxu_, zxu_, sxl_, zxl_;
  // Residuals.
  Eigen::VectorXd Ax_, rd_, req_, ru_, rl_, rxu_, rxl_;
  // Newton directions (affine and combined) and their pieces.
  Eigen::VectorXd dx_, dy_, dsu_, dzu_, dsl_, dzl_, dsxu_, dzxu_, dsxl_, dzxl_;
  Eigen::VectorXd dsu_a_, dzu_a_, dsl_a_, dzl_a_, dsxu_a_, dzxu_a_, dsxl_a_, dzxl_a_;
  Eigen::VectorXd Adx_, wA_, wX_, qA_, qX_, rhs_x_, tmp_n_, tmp_meq_, Hx_;
  Eigen::VectorXd ubf_, lbf_, xubf_, xlbf_;  // bounds with absent sides set to 0
  Eigen::VectorXd inv_diag_;                 // 1 / diagonal of M_'s Cholesky factor
  Eigen::MatrixXd M_, WA_, MinvAeqT_, S_;  // after factor(), M_'s lower triangle holds its Cholesky factor
  double M_diag_max_ = 0;                     // largest |diagonal| of the last assembled M_
  Eigen::LLT<Eigen::MatrixXd> llt_S_;
  // Active-set phase: the side of each row / bound in the working set (+1 upper, −1 lower, 0 none), the
  // equality QP's signed multipliers, and the warm point kept for the interior-point fallback.
  std::vector<signed char> act_row_, act_x_;
  Eigen::VectorXd lam_, lamx_, x_warm_, zu_warm_, zl_warm_, zxu_warm_, zxl_warm_;
  // The working set whose H + Cᵀdiag(ρ)C is factorised in M_ (1 = in the set), whether M_ holds it
  // (eq_factor_valid_), whether by rank-one updates since its last factorisation, and the update vector.
  std::vector<signed char> fact_row_, fact_x_;
  bool eq_factor_valid_ = false, eq_factor_updated_ = false;
  Eigen::VectorXd w_update_;
  double reg_used_ = 0;
  double norm_A_ = 1, norm_h_ = 1, norm_f_ = 1, norm_H_ = 1;
  bool have_solution_ = false;
  bool cold_ok_ = true;
  QpResult result_;
};

}  // namespace dieselmpc::hierarchicalmpc
