#include "dieselmpc/hierarchicalmpc/qp_solver.hpp"

#include "dieselmpc/hierarchicalmpc/qp_cholesky.hpp"

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <limits>

namespace dieselmpc::hierarchicalmpc {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

double inf_norm(const Eigen::VectorXd& v) { return v.size() ? v.lpNorm<Eigen::Infinity>() : 0.0; }

// Largest step t ≤ current such that v + t·dv stays ≥ 0 on the present sides.
double limit_step(double t, const Eigen::VectorXd& mask, const Eigen::VectorXd& v, const Eigen::VectorXd& dv) {
  for (Eigen::Index i = 0; i < v.size(); ++i)
    if (mask[i] > 0 && dv[i] < 0) t = std::min(t, -v[i] / dv[i]);
  return t;
}

// Largest |entry| (the ∞-norm of the entries, as lpNorm<Infinity>), in four lanes: Eigen's reduction ran scalar.
double max_abs(const Eigen::MatrixXd& m) {
  const double* a = m.data();
  const Eigen::Index n = m.size();
  double t0 = 0, t1 = 0, t2 = 0, t3 = 0;
  Eigen::Index i = 0;
  for (; i + 4 <= n; i += 4) {
    t0 = std::max(t0, std::abs(a[i]));
    t1 = std::max(t1, std::abs(a[i + 1]));
    t2 = std::max(t2, std::abs(a[i + 2]));
    t3 = std::max(t3, std::abs(a[i + 3]));
  }
  for (; i < n; ++i) t0 = std::max(t0, std::abs(a[i]));
  return std::max(std::max(t0, t1), std::max(t2, t3));
}

bool all_finite(const Eigen::MatrixXd& m, Eigen::Index& r, Eigen::Index& c) {
  // x·0 is 0 for a finite x and NaN otherwise; the sum runs in SIMD lanes with no early exit (allFinite()
  // did not vectorise). The scalar scan below only locates the first bad entry.
  if (std::isfinite((m.array() * 0.0).sum())) return true;
  for (c = 0; c < m.cols(); ++c)
    for (r = 0; r < m.rows(); ++r)
      if (!std::isfinite(m(r, c))) return false;
  return true;
}

}  // namespace

namespace detail {
// In-place Cholesky L Lᵀ of the lower triangle of a column-major n × n matrix, left-looking by columns: each
// column's update is a run of contiguous axpys (vectorised), four earlier columns at a time. At the MPC sizes (n = 20, 40) Eigen's blocked
// LLT spent more in blocking and packing than in arithmetic. Fails on a pivot ≤ 0, as Eigen's LLT does.
// Both kernels are also compiled for AVX2 and picked at load time (GCC's target_clones: an ifunc), so the portable
// FMU runs them four lanes wide where the CPU has it. Bit-identical to the SSE2 build: the same operations per
// element in the same order, and no FMA to contract into (the "avx2" clone does not enable it, nor does x86-64).
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
#define DMPC_QP_KERNEL __attribute__((target_clones("avx2", "default")))
#else
#define DMPC_QP_KERNEL
#endif

DMPC_QP_KERNEL bool cholesky_lower_in_place(double* a, int n, double* inv_diag) {
  for (int j = 0; j < n; ++j) {
    double* cj = a + static_cast<std::ptrdiff_t>(j) * n;
    int k = 0;
    for (; k + 4 <= j; k += 4) {  // four earlier columns per pass: one load and store of column j per four
      const double* c0 = a + static_cast<std::ptrdiff_t>(k) * n;
      const double* c1 = c0 + n;
      const double* c2 = c1 + n;
      const double* c3 = c2 + n;
      const double l0 = c0[j], l1 = c1[j], l2 = c2[j], l3 = c3[j];
      for (int i = j; i < n; ++i) cj[i] -= (l0 * c0[i] + l1 * c1[i]) + (l2 * c2[i] + l3 * c3[i]);
    }
    for (; k < j; ++k) {
      const double* ck = a + static_cast<std::ptrdiff_t>(k) * n;
      const double ljk = ck[j];
      for (int i = j; i < n; ++i) cj[i] -= ljk * ck[i];
    }
    const double d = cj[j];
    if (d <= 0.0) return false;
    const double l = std::sqrt(d);
    cj[j] = l;
    const double inv = 1.0 / l;
    inv_diag[j] = inv;
    for (int i = j + 1; i < n; ++i) cj[i] *= inv;
  }
  return true;
}

// v ← (L Lᵀ)⁻¹ v with L from cholesky_lower_in_place: forward by columns (axpys), backward by dot products
// down the columns; by the diagonal's reciprocals (a division's latency on every step was a third of it).
DMPC_QP_KERNEL void cholesky_solve_in_place(const double* L, const double* inv_diag, int n, double* v) {
  for (int j = 0; j < n; ++j) {
    const double* cj = L + static_cast<std::ptrdiff_t>(j) * n;
    const double vj = v[j] * inv_diag[j];
    v[j] = vj;
    for (int i = j + 1; i < n; ++i) v[i] -= cj[i] * vj;
  }
  for (int j = n - 1; j >= 0; --j) {
    const double* cj = L + static_cast<std::ptrdiff_t>(j) * n;
    double t0 = 0, t1 = 0, t2 = 0, t3 = 0;  // four chains: one would wait on the add latency
    int i = j + 1;
    for (; i + 4 <= n; i += 4) {
      t0 += cj[i] * v[i];
      t1 += cj[i + 1] * v[i + 1];
      t2 += cj[i + 2] * v[i + 2];
      t3 += cj[i + 3] * v[i + 3];
    }
    for (; i < n; ++i) t0 += cj[i] * v[i];
    v[j] = (v[j] - ((t0 + t1) + (t2 + t3))) * inv_diag[j];
  }
}

// Rank-one update or downdate (qp_cholesky.hpp): for each column k, the rotation that zeroes w_k against L_kk,
// applied down the column (one contiguous pass over L's column and w, vectorised). A zero w_k leaves the column
// as it is (the rotation is the identity), so rows and bounds that touch only late columns cost only those.
DMPC_QP_KERNEL bool cholesky_rank_one_in_place(double* L, double* inv_diag, int n, double* w, int first, double sign,
                                               double min_pivot_ratio) {
  for (int k = first; k < n; ++k) {
    const double wk = w[k];
    if (wk == 0.0) continue;
    double* ck = L + static_cast<std::ptrdiff_t>(k) * n;
    const double lkk = ck[k];
    const double r2 = lkk * lkk + sign * (wk * wk);
    if (!(r2 > min_pivot_ratio * (lkk * lkk))) return false;
    const double r = std::sqrt(r2);
    const double c = r / lkk, sn = wk / lkk, inv_c = lkk / r, ssn = sign * sn;
    ck[k] = r;
    inv_diag[k] = 1.0 / r;
    for (int i = k + 1; i < n; ++i) {
      const double l = (ck[i] + ssn * w[i]) * inv_c;
      w[i] = c * w[i] - sn * l;
      ck[i] = l;
    }
  }
  return true;
}

}  // namespace detail

using detail::cholesky_lower_in_place;
using detail::cholesky_solve_in_place;
using detail::cholesky_rank_one_in_place;

const char* to_string(QpStatus status) {
  switch (status) {
    case QpStatus::Optimal: return "optimal";
    case QpStatus::IterationLimit: return "iteration limit";
    case QpStatus::PrimalInfeasible: return "primal infeasible";
    case QpStatus::DualInfeasible: return "dual infeasible (unbounded)";
    case QpStatus::NumericalFailure: return "numerical failure";
    case QpStatus::InvalidInput: return "invalid input";
  }
  return "unknown";
}

void QpSolver::resize(int n, int meq, int m) {
  if (n == n_ && meq == meq_ && m == m_) return;
  n_ = n;
  meq_ = meq;
  m_ = m;
  for (Eigen::VectorXd* v : {&mu_mask_, &ml_mask_, &su_, &zu_, &sl_, &zl_, &Ax_, &ru_, &rl_, &dsu_, &dzu_,
                             &dsl_, &dzl_, &dsu_a_, &dzu_a_, &dsl_a_, &dzl_a_, &Adx_, &wA_, &qA_, &ubf_, &lbf_})
    v->setZero(m);
  for (Eigen::VectorXd* v : {&mxu_mask_, &mxl_mask_, &x_, &sxu_, &zxu_, &sxl_, &zxl_, &rd_, &rxu_, &rxl_, &dx_,
                             &dsxu_, &dzxu_, &dsxl_, &dzxl_, &dsxu_a_, &dzxu_a_, &dsxl_a_, &dzxl_a_, &wX_, &qX_,
                             &rhs_x_, &tmp_n_, &Hx_, &xubf_, &xlbf_, &inv_diag_})
    v->setZero(n);
  for (Eigen::VectorXd* v : {&y_, &req_, &dy_, &tmp_meq_}) v->setZero(meq);
  for (Eigen::VectorXd* v : {&lam_, &zu_warm_, &zl_warm_}) v->setZero(m);
  for (Eigen::VectorXd* v : {&lamx_, &x_warm_, &zxu_warm_, &zxl_warm_}) v->setZero(n);
  act_row_.assign(static_cast<std::size_t>(m), 0);
  act_x_.assign(static_cast<std::size_t>(n), 0);
  fact_row_.assign(static_cast<std::size_t>(m), 0);
  fact_x_.assign(static_cast<std::size_t>(n), 0);
  eq_factor_valid_ = false;
  w_update_.setZero(n);
  M_.setZero(n, n);
  WA_.setZero(m, n);
  rows_.assign(static_cast<std::size_t>(m), 0);
  idle_rows_.assign(static_cast<std::size_t>(m), 0);
  nz_start_.assign(static_cast<std::size_t>(m) + 1, 0);
  chain_start_.assign(static_cast<std::size_t>(m) + 1, 0);
  chain_rows_.assign(static_cast<std::size_t>(m), 0);
  chain_of_.assign(static_cast<std::size_t>(m), 0);
  chain_last_.assign(static_cast<std::size_t>(m), 0);
  chain_weight_.assign(static_cast<std::size_t>(n), 0.0);
  chain_vw_.assign(static_cast<std::size_t>(n), 0.0);
  nz_col_.assign(static_cast<std::size_t>(m) * n, 0);
  nz_val_.assign(static_cast<std::size_t>(m) * n, 0.0);
  row_norm2_.assign(static_cast<std::size_t>(m), 0.0);
  MinvAeqT_.setZero(n, meq);
  S_.setZero(meq, meq);
  // Size the factorisation's storage by factorising an identity: LLT(n) leaves its info member
  // uninitialised, and move-assigning it read that indeterminate value (UBSan, issue 18 item 5).
  llt_S_.compute(Eigen::MatrixXd::Identity(meq, meq));
  have_solution_ = false;
}

void QpSolver::set_message(const char* fmt, ...) {
  va_list args;
  va_start(args, fmt);
  std::vsnprintf(result_.message.data(), result_.message.size(), fmt, args);
  va_end(args);
}

void QpSolver::set_warm_start(const Eigen::VectorXd& x, const Eigen::VectorXd& y, const Eigen::VectorXd& lambda,
                              const Eigen::VectorXd& mu) {
  if (x.size() != n_ || y.size() != meq_ || lambda.size() != m_ || mu.size() != n_) {
    have_solution_ = false;  // a mismatched guess is ignored: the next solve starts cold
    return;
  }
  x_ = x;
  y_ = y;
  zu_ = lambda.cwiseMax(0.0);
  zl_ = (-lambda).cwiseMax(0.0);
  zxu_ = mu.cwiseMax(0.0);
  zxl_ = (-mu).cwiseMax(0.0);
  have_solution_ = true;
}

void QpSolver::set_warm_start_primal(const Eigen::VectorXd& x) {
  if (x.size() != n_) {
    have_solution_ = false;
    return;
  }
  x_ = x;
  have_solution_ = true;
}

bool QpSolver::validate(const QpProblem& p) {
  const Eigen::Index n = p.f.size(), meq = p.beq.size(), m = p.lb.size();
  if (p.H.rows() != n || p.H.cols() != n || p.Aeq.rows() != meq || (meq > 0 && p.Aeq.cols() != n) ||
      p.A.rows() != m || (m > 0 && p.A.cols() != n) || p.ub.size() != m || p.xlb.size() != n ||
      p.xub.size() != n) {
    set_message("inconsistent sizes: H %ldx%ld, f %ld, Aeq %ldx%ld, beq %ld, A %ldx%ld, lb %ld, ub %ld, xlb %ld, xub %ld",
                long(p.H.rows()), long(p.H.cols()), long(n), long(p.Aeq.rows()), long(p.Aeq.cols()), long(meq),
                long(p.A.rows()), long(p.A.cols()), long(m), long(p.ub.size()), long(p.xlb.size()),
                long(p.xub.size()));
    result_.status = QpStatus::InvalidInput;
    return false;
  }
  Eigen::Index r = 0, c = 0;
  if (!all_finite(p.H, r, c)) { set_message("H(%ld,%ld) = %g is not finite", long(r), long(c), p.H(r, c)); result_.status = QpStatus::InvalidInput; return false; }
  if (!all_finite(p.A, r, c)) { set_message("A(%ld,%ld) = %g is not finite", long(r), long(c), p.A(r, c)); result_.status = QpStatus::InvalidInput; return false; }
  if (!all_finite(p.Aeq, r, c)) { set_message("Aeq(%ld,%ld) = %g is not finite", long(r), long(c), p.Aeq(r, c)); result_.status = QpStatus::InvalidInput; return false; }
  for (Eigen::Index i = 0; i < n; ++i)
    if (!std::isfinite(p.f[i])) { set_message("f(%ld) = %g is not finite", long(i), p.f[i]); result_.status = QpStatus::InvalidInput; return false; }
  for (Eigen::Index i = 0; i < meq; ++i)
    if (!std::isfinite(p.beq[i])) { set_message("beq(%ld) = %g is not finite", long(i), p.beq[i]); result_.status = QpStatus::InvalidInput; return false; }
  const double hmax = max_abs(p.H);
  norm_H_ = hmax;
  for (Eigen::Index j = 0; j < n; ++j)
    for (Eigen::Index i = j + 1; i < n; ++i)
      if (std::abs(p.H(i, j) - p.H(j, i)) > 1e-12 * std::max(1.0, hmax)) {
        set_message("H is not symmetric: H(%ld,%ld) = %g, H(%ld,%ld) = %g", long(i), long(j), p.H(i, j), long(j),
                    long(i), p.H(j, i));
        result_.status = QpStatus::InvalidInput;
        return false;
      }
  auto check_pair = [&](const Eigen::VectorXd& lo, const Eigen::VectorXd& hi, const char* name) {
    for (Eigen::Index i = 0; i < lo.size(); ++i) {
      if (std::isnan(lo[i]) || std::isnan(hi[i]) || lo[i] == kInf || hi[i] == -kInf) {
        set_message("%s bounds at %ld are invalid: [%g, %g]", name, long(i), lo[i], hi[i]);
        result_.status = QpStatus::InvalidInput;
        return false;
      }
      if (lo[i] > hi[i]) {
        set_message("%s bounds at %ld are crossed: lower %g > upper %g", name, long(i), lo[i], hi[i]);
        result_.status = QpStatus::PrimalInfeasible;
        return false;
      }
    }
    return true;
  };
  if (!check_pair(p.lb, p.ub, "constraint (lb <= A x <= ub)")) return false;
  if (!check_pair(p.xlb, p.xub, "variable (xlb <= x <= xub)")) return false;
  return true;
}

void QpSolver::multiply_A(const QpProblem& p, const Eigen::VectorXd& v, Eigen::VectorXd& out) const {
  if (!sparse_products_) {
    out.noalias() = p.A * v;
    return;
  }
  // The rows taking part chain by chain: a chain's rows are prefixes of its last row (the same columns and
  // values), so one running sum along the last row gives each row's product at its own length, by the very
  // operations of its own dot product (bit-identical). The rows without a finite side one by one.
  for (int c = 0; c < num_chains_; ++c) {
    const int k0 = chain_start_[c], k1 = chain_start_[c + 1];
    const int b = nz_start_[chain_rows_[k1 - 1]];
    double t = 0.0;
    int q = 0;
    for (int k = k0; k < k1; ++k) {  // lengths non-decreasing along the chain
      const int i = chain_rows_[k], len = nz_start_[i + 1] - nz_start_[i];
      for (; q < len; ++q) t += nz_val_[b + q] * v[nz_col_[b + q]];
      out[i] = t;
    }
  }
  for (int k = 0; k < num_idle_rows_; ++k) {
    const int i = idle_rows_[k];
    double t = 0.0;
    for (int q = nz_start_[i]; q < nz_start_[i + 1]; ++q) t += nz_val_[q] * v[nz_col_[q]];
    out[i] = t;
  }
}

void QpSolver::add_At_times(const QpProblem& p, const Eigen::VectorXd& v, double sign, Eigen::VectorXd& out) const {
  if (!sparse_products_) {
    out.noalias() += sign * (p.A.transpose() * v);
    return;
  }
  for (int i = 0; i < m_; ++i) {
    const double vi = sign * v[i];
    if (vi == 0.0) continue;
    for (int q = nz_start_[i]; q < nz_start_[i + 1]; ++q) out[nz_col_[q]] += nz_val_[q] * vi;
  }
}

void QpSolver::solve_M(Eigen::VectorXd& v) const { cholesky_solve_in_place(M_.data(), inv_diag_.data(), n_, v.data()); }

void QpSolver::residuals(const QpProblem& p) {
  multiply_A(p, x_, Ax_);
  Hx_.noalias() = p.H * x_;
  rd_ = Hx_ + p.f;
  if (meq_ > 0) rd_.noalias() += p.Aeq.transpose() * y_;
  qA_ = zu_ - zl_;
  if (m_ > 0) add_At_times(p, qA_, 1.0, rd_);
  rd_ += zxu_ - zxl_;
  if (meq_ > 0) {
    req_.noalias() = p.Aeq * x_;
    req_ -= p.beq;
  }
  for (int i = 0; i < m_; ++i) {
    ru_[i] = mu_mask_[i] * (Ax_[i] + su_[i] - ubf_[i]);
    rl_[i] = ml_mask_[i] * (-Ax_[i] + sl_[i] + lbf_[i]);
  }
  for (int i = 0; i < n_; ++i) {
    rxu_[i] = mxu_mask_[i] * (x_[i] + sxu_[i] - xubf_[i]);
    rxl_[i] = mxl_mask_[i] * (-x_[i] + sxl_[i] + xlbf_[i]);
  }
}

bool QpSolver::factor(const QpProblem& p, double reg) {
  for (int i = 0; i < m_; ++i) wA_[i] = mu_mask_[i] * zu_[i] / su_[i] + ml_mask_[i] * zl_[i] / sl_[i];
  for (int i = 0; i < n_; ++i) wX_[i] = mxu_mask_[i] * zxu_[i] / sxu_[i] + mxl_mask_[i] * zxl_[i] / sxl_[i];
  return assemble_and_factor(p, reg);
}

bool QpSolver::assemble_and_factor(const QpProblem& p, double reg) {
  // M = H + Aᵀ W A + W_x, only its lower triangle (what the Cholesky reads).
  M_.triangularView<Eigen::Lower>() = p.H;
  if (num_rows_ > 0 && sparse_rows_) {
    // Σ_r w_r a_r a_rᵀ over the non-zeros, lower triangle only, one nested chain at a time (see solve()):
    // rows a_k that are prefixes (in non-zero order t = 0, 1, ...) of the chain's last row v sum to
    // M(c_q, c_r) += v_r v_q W(q) for r ≤ q, W(q) = Σ of w_k over the rows longer than q. The MPC's band,
    // fuel and reach rows are such chains (row j = the prefix sums up to sample j): one v vᵀ per chain
    // instead of one per row. By columns of M, so one row's writes stay within one column.
    double* M = M_.data();
    double* W = chain_weight_.data();
    double* vw = chain_vw_.data();
    for (int c = 0; c < num_chains_; ++c) {
      const int k0 = chain_start_[c], k1 = chain_start_[c + 1];
      const int last = chain_rows_[k1 - 1];
      const int b = nz_start_[last], len = nz_start_[last + 1] - b;
      if (len == 0) continue;
      std::fill(W, W + len, 0.0);
      bool any = false;
      for (int k = k0; k < k1; ++k) {
        const int i = chain_rows_[k], l = nz_start_[i + 1] - nz_start_[i];
        if (l > 0 && wA_[i] != 0.0) {
          W[l - 1] += wA_[i];
          any = true;
        }
      }
      if (!any) continue;
      for (int t = len - 2; t >= 0; --t) W[t] += W[t + 1];
      for (int t = 0; t < len; ++t) vw[t] = nz_val_[b + t] * W[t];
      for (int r = 0; r < len; ++r) {
        const double vr = nz_val_[b + r];
        double* col = M + static_cast<std::ptrdiff_t>(nz_col_[b + r]) * n_;
        for (int q = r; q < len; ++q) col[nz_col_[b + q]] += vr * vw[q];
      }
    }
  } else if (num_rows_ > 0) {
    // Dense rows: a symmetric rank update with √W·A (half the work of a general product). Only rows with
    // a finite side take part, so a disabled soft limit costs nothing.
    for (int k = 0; k < num_rows_; ++k) {
      const int i = rows_[k];
      WA_.row(k) = std::sqrt(wA_[i]) * p.A.row(i);
    }
    M_.selfadjointView<Eigen::Lower>().rankUpdate(WA_.topRows(num_rows_).transpose());
  }
  M_.diagonal() += wX_;
  M_.diagonal().array() += reg;
  M_diag_max_ = n_ > 0 ? M_.diagonal().cwiseAbs().maxCoeff() : 0.0;
  if (!cholesky_lower_in_place(M_.data(), n_, inv_diag_.data())) return false;  // M_'s lower triangle becomes its factor
  if (meq_ > 0) {
    MinvAeqT_ = p.Aeq.transpose();
    for (int c = 0; c < meq_; ++c) cholesky_solve_in_place(M_.data(), inv_diag_.data(), n_, MinvAeqT_.col(c).data());
    S_.noalias() = p.Aeq * MinvAeqT_;
    S_.diagonal().array() += reg;
    llt_S_.compute(S_);
    if (llt_S_.info() != Eigen::Success) return false;
  }
  return true;
}

// One Newton solve of the perturbed KKT system. Complementarity target per side:
// affine: s∘z; corrector: s∘z + Δs_aff∘Δz_aff − σμ.
void QpSolver::solve_newton(const QpProblem& p, bool corrector, double sigma_mu) {
  auto rc = [&](double s, double z, double dsa, double dza) {
    return corrector ? s * z + dsa * dza - sigma_mu : s * z;
  };
  for (int i = 0; i < m_; ++i) {
    const double qu = mu_mask_[i] * (-rc(su_[i], zu_[i], dsu_a_[i], dzu_a_[i]) + zu_[i] * ru_[i]) / su_[i];
    const double ql = ml_mask_[i] * (-rc(sl_[i], zl_[i], dsl_a_[i], dzl_a_[i]) + zl_[i] * rl_[i]) / sl_[i];
    qA_[i] = qu - ql;
  }
  for (int i = 0; i < n_; ++i) {
    const double qu = mxu_mask_[i] * (-rc(sxu_[i], zxu_[i], dsxu_a_[i], dzxu_a_[i]) + zxu_[i] * rxu_[i]) / sxu_[i];
    const double ql = mxl_mask_[i] * (-rc(sxl_[i], zxl_[i], dsxl_a_[i], dzxl_a_[i]) + zxl_[i] * rxl_[i]) / sxl_[i];
    qX_[i] = qu - ql;
  }
  rhs_x_ = -rd_ - qX_;
  if (m_ > 0) add_At_times(p, qA_, -1.0, rhs_x_);
  if (meq_ > 0) {
    tmp_n_ = rhs_x_;
    solve_M(tmp_n_);
    tmp_meq_.noalias() = p.Aeq * tmp_n_;
    tmp_meq_ += req_;
    dy_ = tmp_meq_;
    llt_S_.solveInPlace(dy_);
    dx_ = tmp_n_;
    dx_.noalias() -= MinvAeqT_ * dy_;
  } else {
    dx_ = rhs_x_;
    solve_M(dx_);
  }
  multiply_A(p, dx_, Adx_);
  for (int i = 0; i < m_; ++i) {
    dsu_[i] = mu_mask_[i] * (-ru_[i] - Adx_[i]);
    dzu_[i] = mu_mask_[i] * (-rc(su_[i], zu_[i], dsu_a_[i], dzu_a_[i]) - zu_[i] * dsu_[i]) / su_[i];
    dsl_[i] = ml_mask_[i] * (-rl_[i] + Adx_[i]);
    dzl_[i] = ml_mask_[i] * (-rc(sl_[i], zl_[i], dsl_a_[i], dzl_a_[i]) - zl_[i] * dsl_[i]) / sl_[i];
  }
  for (int i = 0; i < n_; ++i) {
    dsxu_[i] = mxu_mask_[i] * (-rxu_[i] - dx_[i]);
    dzxu_[i] = mxu_mask_[i] * (-rc(sxu_[i], zxu_[i], dsxu_a_[i], dzxu_a_[i]) - zxu_[i] * dsxu_[i]) / sxu_[i];
    dsxl_[i] = mxl_mask_[i] * (-rxl_[i] + dx_[i]);
    dzxl_[i] = mxl_mask_[i] * (-rc(sxl_[i], zxl_[i], dsxl_a_[i], dzxl_a_[i]) - zxl_[i] * dsxl_[i]) / sxl_[i];
  }
}

double QpSolver::max_step() const {
  double t = kInf;
  t = limit_step(t, mu_mask_, su_, dsu_);
  t = limit_step(t, mu_mask_, zu_, dzu_);
  t = limit_step(t, ml_mask_, sl_, dsl_);
  t = limit_step(t, ml_mask_, zl_, dzl_);
  t = limit_step(t, mxu_mask_, sxu_, dsxu_);
  t = limit_step(t, mxu_mask_, zxu_, dzxu_);
  t = limit_step(t, mxl_mask_, sxl_, dsxl_);
  t = limit_step(t, mxl_mask_, zxl_, dzxl_);
  return t;
}

void QpSolver::cold_start(const QpProblem& p, const QpSettings& s) {
  // x0 minimises ½xᵀHx + fᵀx + ½‖Gx − h‖² subject to Aeq x = beq (two-sided rows centre x0 in their band).
  for (int i = 0; i < m_; ++i) {
    su_[i] = sl_[i] = 1.0;
    zu_[i] = mu_mask_[i];
    zl_[i] = ml_mask_[i];
  }
  for (int i = 0; i < n_; ++i) {
    sxu_[i] = sxl_[i] = 1.0;
    zxu_[i] = mxu_mask_[i];
    zxl_[i] = mxl_mask_[i];
  }
  const bool ok = factor(p, s.regularization * std::max(1.0, norm_H_));
  if (ok) {
    for (int i = 0; i < m_; ++i) qA_[i] = mu_mask_[i] * ubf_[i] - ml_mask_[i] * lbf_[i];
    rhs_x_ = -p.f + mxu_mask_.cwiseProduct(xubf_) - mxl_mask_.cwiseProduct(xlbf_);
    if (m_ > 0) add_At_times(p, qA_, 1.0, rhs_x_);
    tmp_n_ = rhs_x_;
    solve_M(tmp_n_);
    if (meq_ > 0) {
      tmp_meq_.noalias() = p.Aeq * tmp_n_;
      tmp_meq_ -= p.beq;
      y_ = tmp_meq_;
      llt_S_.solveInPlace(y_);
      x_ = tmp_n_;
      x_.noalias() -= MinvAeqT_ * y_;
    } else {
      x_ = tmp_n_;
    }
    if (!x_.allFinite()) x_.setZero();
  } else {
    x_.setZero();
    y_.setZero();
  }
  if (!y_.allFinite()) y_.setZero();
  cold_ok_ = ok;
  multiply_A(p, x_, Ax_);
  for (int i = 0; i < m_; ++i) {
    su_[i] = mu_mask_[i] > 0 ? std::max(ubf_[i] - Ax_[i], 1.0) : 1.0;
    sl_[i] = ml_mask_[i] > 0 ? std::max(Ax_[i] - lbf_[i], 1.0) : 1.0;
  }
  for (int i = 0; i < n_; ++i) {
    sxu_[i] = mxu_mask_[i] > 0 ? std::max(xubf_[i] - x_[i], 1.0) : 1.0;
    sxl_[i] = mxl_mask_[i] > 0 ? std::max(x_[i] - xlbf_[i], 1.0) : 1.0;
  }
}

void QpSolver::warm_point(const QpProblem& p) {
  // Start at the given primal point with slacks and multipliers pushed off the boundary, so that the
  // first iterates are well centred: θ balances re-centring cost against distance to the solution.
  constexpr double theta = 1e-2;
  multiply_A(p, x_, Ax_);
  for (int i = 0; i < m_; ++i) {
    su_[i] = mu_mask_[i] > 0 ? std::max(ubf_[i] - Ax_[i], theta) : 1.0;
    sl_[i] = ml_mask_[i] > 0 ? std::max(Ax_[i] - lbf_[i], theta) : 1.0;
    zu_[i] = mu_mask_[i] > 0 ? std::max(zu_[i], theta) : 0.0;
    zl_[i] = ml_mask_[i] > 0 ? std::max(zl_[i], theta) : 0.0;
  }
  for (int i = 0; i < n_; ++i) {
    sxu_[i] = mxu_mask_[i] > 0 ? std::max(xubf_[i] - x_[i], theta) : 1.0;
    sxl_[i] = mxl_mask_[i] > 0 ? std::max(x_[i] - xlbf_[i], theta) : 1.0;
    zxu_[i] = mxu_mask_[i] > 0 ? std::max(zxu_[i], theta) : 0.0;
    zxl_[i] = mxl_mask_[i] > 0 ? std::max(zxl_[i], theta) : 0.0;
  }
}

// The scale of the primal residuals at the current point: max(1, ‖h‖, ‖Ax‖, ‖x‖) (Ax_ must be current).
double QpSolver::primal_scale() const { return std::max({1.0, norm_h_, inf_norm(Ax_), inf_norm(x_)}); }

// The termination test of the interior-point iterates (docs/hierarchicalmpc.md, section 1), on the residuals of
// the current point (residuals() must have been called).
bool QpSolver::converged(const QpProblem& p, const QpSettings& s, double& pres, double& pscale, double& dres,
                         double& dscale, double& gap) const {
  gap = su_.dot(zu_) + sl_.dot(zl_) + sxu_.dot(zxu_) + sxl_.dot(zxl_);
  const double pobj = 0.5 * x_.dot(Hx_) + p.f.dot(x_);
  pres = std::max({inf_norm(req_), inf_norm(ru_), inf_norm(rl_), inf_norm(rxu_), inf_norm(rxl_)});
  pscale = primal_scale();
  double gtz = 0;  // ‖Aeqᵀy + Aᵀλ + μ‖ = ‖rd − Hx − f‖
  for (int i = 0; i < n_; ++i) gtz = std::max(gtz, std::abs(rd_[i] - Hx_[i] - p.f[i]));
  dscale = std::max({1.0, norm_f_, inf_norm(Hx_), gtz});
  dres = inf_norm(rd_);
  return pres <= s.tol_feasibility * pscale && dres <= s.tol_stationarity * dscale &&
         gap <= s.tol_complementarity * std::max(1.0, std::abs(pobj));
}

// The equality QP of the working set (act_row_, act_x_): minimise ½xᵀHx + fᵀx with the working rows and
// bounds held at their sides, C x = d. Solved by the method of multipliers on one factorisation of
// M = H + ρ CᵀC: x = M⁻¹(−f + Cᵀ(ρd − λ)), λ ← λ + ρ(Cx − d). Its fixed point is the equality QP's KKT point
// (Hx + f + Cᵀλ = 0, Cx = d), and each pass is one iterative refinement on it, so a large ρ (λ contracts by
// about 1/(1 + ρσ_min(C H⁻¹Cᵀ)) per pass) costs digits in no iterate's residual. M is not positive definite
// when the working set leaves a direction of zero curvature free (an EMPC slack with neither its bound nor its
// row in the set): false, like a failure to converge, and the caller falls back to the interior point.
bool QpSolver::solve_equality_qp(const QpProblem& p, const QpSettings& s) {
  // ρ per working row, relative to H and that row's own scale (one ρ for rows of very different norms left
  // the small ones contracting slowly): M = H + Cᵀ diag(ρ) C, λᵢ ← λᵢ + ρᵢ(cᵢx − dᵢ).
  // 10⁵ (was 10³): each pass contracts λ about 100× more, so fewer passes; the passes refine round-off away.
  const double rho_H = 1e5 * std::max(1.0, norm_H_);
  for (int i = 0; i < m_; ++i) wA_[i] = act_row_[i] != 0 && row_norm2_[i] > 0 ? rho_H / row_norm2_[i] : 0.0;
  for (int i = 0; i < n_; ++i) wX_[i] = act_x_[i] != 0 ? rho_H : 0.0;
  // The last working set's factor, updated by the rows and bounds that changed; else assembled and factorised.
  // No regularisation: δI would stay in the solution's stationarity (δ‖x‖), which no pass refines away.
  if (!update_equality_factor(s, rho_H)) {
    eq_factor_valid_ = false;
    if (!assemble_and_factor(p, 0.0)) return false;
    eq_factor_updated_ = false;
  }
  for (int i = 0; i < m_; ++i) fact_row_[i] = wA_[i] > 0 ? 1 : 0;
  for (int i = 0; i < n_; ++i) fact_x_[i] = act_x_[i] != 0 ? 1 : 0;
  eq_factor_valid_ = true;
  auto row_target = [&](int i) { return act_row_[i] > 0 ? ubf_[i] : lbf_[i]; };
  auto x_target = [&](int i) { return act_x_[i] > 0 ? xubf_[i] : xlbf_[i]; };
  constexpr int kMaxPasses = 20;
  double r_last = kInf;
  for (int pass = 0; pass < kMaxPasses; ++pass) {
    for (int i = 0; i < m_; ++i) qA_[i] = act_row_[i] != 0 ? wA_[i] * row_target(i) - lam_[i] : 0.0;
    for (int i = 0; i < n_; ++i) x_[i] = -p.f[i] + (act_x_[i] != 0 ? wX_[i] * x_target(i) - lamx_[i] : 0.0);
    if (m_ > 0) add_At_times(p, qA_, 1.0, x_);
    solve_M(x_);
    multiply_A(p, x_, Ax_);
    double r_max = 0;
    for (int i = 0; i < m_; ++i)
      if (act_row_[i] != 0) {
        const double r = Ax_[i] - row_target(i);
        lam_[i] += wA_[i] * r;
        r_max = std::max(r_max, std::abs(r));
      }
    for (int i = 0; i < n_; ++i)
      if (act_x_[i] != 0) {
        const double r = x_[i] - x_target(i);
        lamx_[i] += wX_[i] * r;
        r_max = std::max(r_max, std::abs(r));
      }
    if (!x_.allFinite()) return false;
    const double pscale = primal_scale();
    // Converged well inside the tolerance, or stalled at round-off (the final KKT test decides).
    if (r_max <= 1e-3 * s.tol_feasibility * pscale || (pass > 0 && r_max > 0.5 * r_last)) return true;
    r_last = r_max;
  }
  return false;
}

// M_ holds the factor of the working set fact_row_/fact_x_ (eq_factor_valid_): update it to the one of act_row_/act_x_
// (weights wA_, wX_ already set for it) by one rank-one update per added row or bound and one downdate per dropped
// one, additions first (they keep the matrix safely definite). w = √ρᵢ·aᵢ over the row's non-zeros, √ρ·e_j for a
// bound; a side switched on a pinned pair (lb = ub) leaves M as it is. False: more changes than
// max_rank_one_changes, no valid factor, or a downdate cancelled its pivot (M_ is then stale: the caller refactorises).
bool QpSolver::update_equality_factor(const QpSettings& s, double rho_H) {
  if (!eq_factor_valid_ || s.max_rank_one_changes <= 0) return false;
  int changes = 0;
  for (int i = 0; i < m_; ++i) changes += (wA_[i] > 0) != (fact_row_[i] != 0);
  for (int i = 0; i < n_; ++i) changes += (act_x_[i] != 0) != (fact_x_[i] != 0);
  if (changes > s.max_rank_one_changes) return false;
  if (changes == 0) return true;
  // A downdate leaving less than 10⁻¹⁰ of a pivot's square has cancelled ten digits of it (or the matrix is
  // singular: a zero-curvature slack left free): the fresh factorisation decides.
  constexpr double kMinPivotRatio = 1e-10;
  double* w = w_update_.data();
  int applied = 0;  // counted into result_ only when the whole update is kept (a refused downdate discards it)
  for (int pass = 0; pass < 2; ++pass) {
    const bool adding = pass == 0;
    const double sign = adding ? 1.0 : -1.0;
    for (int i = 0; i < m_; ++i) {
      const bool now = wA_[i] > 0, was = fact_row_[i] != 0;
      if (now == was || now != adding) continue;
      const double sq = std::sqrt(rho_H / row_norm2_[i]);  // the weight it has (now) or had (was) in M
      std::fill(w, w + n_, 0.0);
      int first = n_;
      for (int q = nz_start_[i]; q < nz_start_[i + 1]; ++q) {
        w[nz_col_[q]] = sq * nz_val_[q];
        first = std::min(first, nz_col_[q]);
      }
      if (!cholesky_rank_one_in_place(M_.data(), inv_diag_.data(), n_, w, first, sign, kMinPivotRatio)) return false;
      ++applied;
    }
    for (int i = 0; i < n_; ++i) {
      const bool now = act_x_[i] != 0, was = fact_x_[i] != 0;
      if (now == was || now != adding) continue;
      std::fill(w, w + n_, 0.0);
      w[i] = std::sqrt(rho_H);
      if (!cholesky_rank_one_in_place(M_.data(), inv_diag_.data(), n_, w, i, sign, kMinPivotRatio)) return false;
      ++applied;
    }
  }
  result_.factor_updates += applied;
  eq_factor_updated_ = true;
  return true;
}

// Primal-dual active-set steps from the warm point's active set (section 1 of the doc): a side is in the first
// working set where its multiplier exceeds its slack at the warm x. Each step solves the working set's equality
// QP, then drops the sides whose multiplier has the wrong sign and adds the violated ones; when nothing changes,
// the point is returned if it passes the interior point's own termination test (slacks max(h − gx, 0),
// multipliers the equality QP's). True: result_ holds the solution. False: x_ and the multipliers are the warm
// point again, for the interior point.
bool QpSolver::active_set_phase(const QpProblem& p, const QpSettings& s) {
  eq_factor_valid_ = false;  // M_ holds nothing of this problem yet
  x_warm_ = x_;
  zu_warm_ = zu_; zl_warm_ = zl_; zxu_warm_ = zxu_; zxl_warm_ = zxl_;
  multiply_A(p, x_, Ax_);
  for (int i = 0; i < m_; ++i) {
    const double up = mu_mask_[i] > 0 && zu_[i] > std::max(ubf_[i] - Ax_[i], 0.0) ? zu_[i] : 0.0;
    const double lo = ml_mask_[i] > 0 && zl_[i] > std::max(Ax_[i] - lbf_[i], 0.0) ? zl_[i] : 0.0;
    act_row_[i] = up > lo ? 1 : (lo > 0 ? -1 : 0);
    lam_[i] = act_row_[i] > 0 ? zu_[i] : (act_row_[i] < 0 ? -zl_[i] : 0.0);
  }
  for (int i = 0; i < n_; ++i) {
    const double up = mxu_mask_[i] > 0 && zxu_[i] > std::max(xubf_[i] - x_[i], 0.0) ? zxu_[i] : 0.0;
    const double lo = mxl_mask_[i] > 0 && zxl_[i] > std::max(x_[i] - xlbf_[i], 0.0) ? zxl_[i] : 0.0;
    act_x_[i] = up > lo ? 1 : (lo > 0 ? -1 : 0);
    lamx_[i] = act_x_[i] > 0 ? zxu_[i] : (act_x_[i] < 0 ? -zxl_[i] : 0.0);
  }
  // A multiplier this close to 0 is taken as 0: clamping it moves the stationarity residual by less than the
  // interior point's tolerance, which the final test checks anyway.
  const double lam_tol = 1e-3 * s.tol_stationarity * std::max(1.0, norm_f_);
  auto restore = [&]() {
    x_ = x_warm_;
    zu_ = zu_warm_; zl_ = zl_warm_; zxu_ = zxu_warm_; zxl_ = zxl_warm_;
    return false;
  };
  for (int k = 0; k < s.max_active_set_solves; ++k) {
    ++result_.active_set_solves;
    if (!solve_equality_qp(p, s)) return restore();
    const double vtol = s.tol_feasibility * primal_scale();
    bool changed = false;
    // One side per row or bound: +1 upper, −1 lower; a wrong-signed multiplier of a pinned pair (lb = ub)
    // moves it to the other side.
    auto update = [&](signed char& a, double lam, double g, double lo, double hi, double has_lo, double has_hi) {
      if (a > 0 && lam < -lam_tol) { a = (has_lo > 0 && lo == hi) ? -1 : 0; changed = true; }
      else if (a < 0 && lam > lam_tol) { a = (has_hi > 0 && lo == hi) ? 1 : 0; changed = true; }
      else if (a == 0 && has_hi > 0 && g > hi + vtol) { a = 1; changed = true; }
      else if (a == 0 && has_lo > 0 && g < lo - vtol) { a = -1; changed = true; }
    };
    for (int i = 0; i < m_; ++i) update(act_row_[i], lam_[i], Ax_[i], lbf_[i], ubf_[i], ml_mask_[i], mu_mask_[i]);
    for (int i = 0; i < n_; ++i) update(act_x_[i], lamx_[i], x_[i], xlbf_[i], xubf_[i], mxl_mask_[i], mxu_mask_[i]);
    if (changed) {
      for (int i = 0; i < m_; ++i) if (act_row_[i] == 0) lam_[i] = 0.0;
      for (int i = 0; i < n_; ++i) if (act_x_[i] == 0) lamx_[i] = 0.0;
      continue;
    }
    // The working set is optimal: multipliers and slacks in the interior point's variables, then its test.
    for (int i = 0; i < m_; ++i) {
      zu_[i] = act_row_[i] > 0 ? std::max(lam_[i], 0.0) : 0.0;
      zl_[i] = act_row_[i] < 0 ? std::max(-lam_[i], 0.0) : 0.0;
      su_[i] = mu_mask_[i] > 0 ? std::max(ubf_[i] - Ax_[i], 0.0) : 1.0;
      sl_[i] = ml_mask_[i] > 0 ? std::max(Ax_[i] - lbf_[i], 0.0) : 1.0;
    }
    for (int i = 0; i < n_; ++i) {
      zxu_[i] = act_x_[i] > 0 ? std::max(lamx_[i], 0.0) : 0.0;
      zxl_[i] = act_x_[i] < 0 ? std::max(-lamx_[i], 0.0) : 0.0;
      sxu_[i] = mxu_mask_[i] > 0 ? std::max(xubf_[i] - x_[i], 0.0) : 1.0;
      sxl_[i] = mxl_mask_[i] > 0 ? std::max(x_[i] - xlbf_[i], 0.0) : 1.0;
    }
    residuals(p);
    double pres, pscale, dres, dscale, gap;
    if (!converged(p, s, pres, pscale, dres, dscale, gap)) {
      // A factor by rank-one updates carries their round-off into the equality QP's fixed point: the same working
      // set once more on a fresh factorisation before giving up.
      if (eq_factor_updated_) {
        eq_factor_valid_ = false;
        continue;
      }
      return restore();
    }
    result_.active_set = true;
    result_.iterations = result_.active_set_solves;
    finish(p, QpStatus::Optimal);
    return true;
  }
  return restore();
}

bool QpSolver::primal_infeasible(const QpProblem& p, const QpSettings& s, double relax) {
  // Farkas: y, z ≥ 0 with Aeqᵀy + Gᵀz = 0 and beqᵀy + hᵀz < 0 prove {Aeq x = beq, Gx ≤ h} empty.
  double nu = inf_norm(y_);
  nu = std::max({nu, inf_norm(zu_), inf_norm(zl_), inf_norm(zxu_), inf_norm(zxl_)});
  if (!(nu > 0)) return false;
  // Aeqᵀy + Gᵀz = rd − Hx − f.
  double stat = 0;
  for (int i = 0; i < n_; ++i) stat = std::max(stat, std::abs(rd_[i] - Hx_[i] - p.f[i]));
  if (stat / nu > relax * s.tol_infeasibility * std::max(1.0, norm_A_)) return false;
  double gap = p.beq.dot(y_);
  for (int i = 0; i < m_; ++i) gap += mu_mask_[i] * ubf_[i] * zu_[i] - ml_mask_[i] * lbf_[i] * zl_[i];
  for (int i = 0; i < n_; ++i) gap += mxu_mask_[i] * xubf_[i] * zxu_[i] - mxl_mask_[i] * xlbf_[i] * zxl_[i];
  if (gap / nu < -s.tol_certificate_gap) {
    set_message("Farkas certificate: |Aeq'y + G'z| = %.2e, b'y + h'z = %.3e (normalised)", stat / nu, gap / nu);
    return true;
  }
  return false;
}

bool QpSolver::dual_infeasible(const QpProblem& p, const QpSettings& s) {
  // A ray d = x/‖x‖ with Hd ≈ 0, Aeq d ≈ 0, Gd ≤ ≈0 and fᵀd < 0 proves the objective unbounded below.
  const double nu = inf_norm(x_);
  if (!(nu > 0)) return false;
  const double tol = s.tol_infeasibility;
  const double fd = p.f.dot(x_) / nu;
  if (fd > -s.tol_certificate_gap * std::max(1.0, norm_f_)) return false;
  if (inf_norm(Hx_) / nu > tol * std::max(1.0, norm_H_)) return false;
  if (meq_ > 0 && inf_norm(req_ + p.beq) / nu > tol * std::max(1.0, norm_A_)) return false;
  const double gtol = tol * std::max(1.0, norm_A_);
  for (int i = 0; i < m_; ++i) {
    if (mu_mask_[i] > 0 && Ax_[i] / nu > gtol) return false;
    if (ml_mask_[i] > 0 && -Ax_[i] / nu > gtol) return false;
  }
  for (int i = 0; i < n_; ++i) {
    if (mxu_mask_[i] > 0 && x_[i] / nu > tol) return false;
    if (mxl_mask_[i] > 0 && -x_[i] / nu > tol) return false;
  }
  set_message("unbounded ray: f'd = %.3e with |Hd| = %.2e (d = x/|x|, |x| = %.2e)", fd, inf_norm(Hx_) / nu, nu);
  return true;
}

void QpSolver::finish(const QpProblem& p, QpStatus status) {
  result_.status = status;
  result_.objective = 0.5 * x_.dot(Hx_) + p.f.dot(x_);
  KktResidual& k = result_.kkt;
  k.stationarity = inf_norm(rd_);
  double pf = meq_ > 0 ? inf_norm(req_) : 0.0;
  double df = 0, cp = 0;
  for (int i = 0; i < m_; ++i) {
    if (mu_mask_[i] > 0) {
      pf = std::max(pf, Ax_[i] - ubf_[i]);
      df = std::max(df, -zu_[i]);
      cp = std::max(cp, std::abs(zu_[i] * (ubf_[i] - Ax_[i])));
    }
    if (ml_mask_[i] > 0) {
      pf = std::max(pf, lbf_[i] - Ax_[i]);
      df = std::max(df, -zl_[i]);
      cp = std::max(cp, std::abs(zl_[i] * (Ax_[i] - lbf_[i])));
    }
  }
  for (int i = 0; i < n_; ++i) {
    if (mxu_mask_[i] > 0) {
      pf = std::max(pf, x_[i] - xubf_[i]);
      df = std::max(df, -zxu_[i]);
      cp = std::max(cp, std::abs(zxu_[i] * (xubf_[i] - x_[i])));
    }
    if (mxl_mask_[i] > 0) {
      pf = std::max(pf, xlbf_[i] - x_[i]);
      df = std::max(df, -zxl_[i]);
      cp = std::max(cp, std::abs(zxl_[i] * (x_[i] - xlbf_[i])));
    }
  }
  k.primal_feasibility = std::max(pf, 0.0);
  k.dual_feasibility = df;
  k.complementarity = cp;
  have_solution_ = x_.allFinite() && y_.allFinite();
  if (status == QpStatus::Optimal) result_.message[0] = '\0';
}

const QpResult& QpSolver::solve(const QpProblem& p, const QpSettings& s, bool warm_start) {
  result_ = QpResult{};
  if (!validate(p)) return result_;
  const int n = static_cast<int>(p.f.size()), meq = static_cast<int>(p.beq.size()),
            m = static_cast<int>(p.lb.size());
  const bool sizes_kept = (n == n_ && meq == meq_ && m == m_);
  resize(n, meq, m);

  num_ineq_ = 0;
  num_rows_ = 0;
  num_idle_rows_ = 0;
  norm_h_ = 0;
  for (int i = 0; i < m_; ++i) {
    if (std::isfinite(p.ub[i]) || std::isfinite(p.lb[i])) rows_[num_rows_++] = i;
    else idle_rows_[num_idle_rows_++] = i;
    mu_mask_[i] = std::isfinite(p.ub[i]) ? 1.0 : 0.0;
    ml_mask_[i] = std::isfinite(p.lb[i]) ? 1.0 : 0.0;
    ubf_[i] = mu_mask_[i] > 0 ? p.ub[i] : 0.0;
    lbf_[i] = ml_mask_[i] > 0 ? p.lb[i] : 0.0;
    num_ineq_ += int(mu_mask_[i] + ml_mask_[i]);
    norm_h_ = std::max({norm_h_, std::abs(ubf_[i]), std::abs(lbf_[i])});
  }
  for (int i = 0; i < n_; ++i) {
    mxu_mask_[i] = std::isfinite(p.xub[i]) ? 1.0 : 0.0;
    mxl_mask_[i] = std::isfinite(p.xlb[i]) ? 1.0 : 0.0;
    xubf_[i] = mxu_mask_[i] > 0 ? p.xub[i] : 0.0;
    xlbf_[i] = mxl_mask_[i] > 0 ? p.xlb[i] : 0.0;
    num_ineq_ += int(mxu_mask_[i] + mxl_mask_[i]);
    norm_h_ = std::max({norm_h_, std::abs(xubf_[i]), std::abs(xlbf_[i])});
  }
  norm_h_ = std::max(norm_h_, inf_norm(p.beq));
  // Sparsity pattern of the rows that take part (the storage is sized once, in resize()).
  {
    // Over every row (the products A·v need them all), counting the rows that take part separately.
    // Each row's squared norm too (the active-set phase's ρ per row), summed in the non-zeros' order.
    int nnz = 0, nnz_taking_part = 0;
    double a_max = 0;  // ‖A‖ over the entries, read here anyway
    nz_start_[0] = 0;
    for (int i = 0; i < m_; ++i) {
      double a2 = 0;
      for (int j = 0; j < n_; ++j) {
        const double a = p.A(i, j);
        nz_col_[nnz] = j;  // written for every entry, kept for the non-zeros: no branch on the pattern
        nz_val_[nnz] = a;
        a2 += a * a;  // + 0 on a zero: the sum is the non-zeros' own
        a_max = std::max(a_max, std::abs(a));
        nnz += a != 0.0;
      }
      row_norm2_[i] = a2;
      nz_start_[i + 1] = nnz;
      if (std::isfinite(p.ub[i]) || std::isfinite(p.lb[i])) nnz_taking_part += nz_start_[i + 1] - nz_start_[i];
    }
    sparse_rows_ = num_rows_ > 0 && nnz_taking_part < s.sparse_row_density * double(num_rows_) * double(n_);
    // Nested chains among the rows taking part: each row's non-zeros (columns and values) are the first
    // ones of the chain's next row. A row joins the most recent of the last kChainLookBack chains whose last
    // row it extends (the airpath's two actuators interleave their chains), else starts a chain. chain_rows_
    // lists the rows chain by chain (each in order), chain_start_ where each chain begins, then num_rows_.
    constexpr int kChainLookBack = 4;
    auto extends = [&](int prev, int cur) {
      const int bp = nz_start_[prev], lp = nz_start_[prev + 1] - bp, bc = nz_start_[cur];
      if (nz_start_[cur + 1] - bc < lp) return false;
      for (int t = 0; t < lp; ++t)
        if (nz_col_[bc + t] != nz_col_[bp + t] || nz_val_[bc + t] != nz_val_[bp + t]) return false;
      return true;
    };
    int chains = 0;
    for (int k = 0; k < num_rows_; ++k) {
      const int i = rows_[k];
      int joined = -1;
      for (int c = chains - 1; c >= 0 && c >= chains - kChainLookBack && joined < 0; --c)
        if (extends(chain_last_[c], i)) joined = c;
      if (joined < 0) joined = chains++;
      chain_last_[joined] = i;
      chain_of_[k] = joined;
    }
    // Counting sort of the rows by chain (stable: each chain keeps the rows' order).
    std::fill(chain_start_.begin(), chain_start_.begin() + chains + 1, 0);
    for (int k = 0; k < num_rows_; ++k) ++chain_start_[chain_of_[k] + 1];
    for (int c = 0; c < chains; ++c) chain_start_[c + 1] += chain_start_[c];
    for (int k = 0; k < num_rows_; ++k) chain_rows_[chain_start_[chain_of_[k]]++] = rows_[k];
    for (int c = chains; c > 0; --c) chain_start_[c] = chain_start_[c - 1];
    chain_start_[0] = 0;
    num_chains_ = chains;
    sparse_products_ = m_ > 0 && nnz < s.sparse_row_density * double(m_) * double(n_);
    norm_A_ = std::max(a_max, max_abs(p.Aeq));
  }
  // norm_H_ = max |H_ij|, set by validate().
  norm_f_ = inf_norm(p.f);

  result_.warm_started = warm_start && sizes_kept && have_solution_;
  if (result_.warm_started && meq_ == 0 && s.max_active_set_solves > 0 && active_set_phase(p, s)) return result_;
  if (result_.warm_started)
    warm_point(p);
  else
    cold_start(p, s);
  if (!result_.warm_started && !cold_ok_) {
    residuals(p);
    set_message("H + G'G is not positive definite: H is not positive semidefinite (non-convex problem)%s",
                meq_ > 0 ? " or the equality rows are linearly dependent" : "");
    finish(p, QpStatus::NumericalFailure);
    return result_;
  }

  double reg = s.regularization * std::max(1.0, norm_H_);
  int tiny_steps = 0;
  for (int it = 0;; ++it) {
    residuals(p);
    result_.iterations = it + result_.active_set_solves;
    if (!x_.allFinite() || !rd_.allFinite()) {
      set_message("non-finite iterate at iteration %d", it);
      finish(p, QpStatus::NumericalFailure);
      return result_;
    }
    double pres, pscale, dres, dscale, gap;
    if (converged(p, s, pres, pscale, dres, dscale, gap)) {
      finish(p, QpStatus::Optimal);
      return result_;
    }
    if (primal_infeasible(p, s, 1.0)) {
      finish(p, QpStatus::PrimalInfeasible);
      return result_;
    }
    if (dual_infeasible(p, s)) {
      finish(p, QpStatus::DualInfeasible);
      return result_;
    }
    if (it >= s.max_iterations) {
      set_message("%d iterations: primal residual %.2e, dual residual %.2e, gap %.2e", it, pres / pscale,
                  dres / dscale, gap);
      finish(p, QpStatus::IterationLimit);
      return result_;
    }
    bool ok = factor(p, reg);
    if (!ok) {
      // Large barrier weights can make M lose definiteness to round-off: regularise relative to its diagonal.
      const double dmax = M_diag_max_;
      for (double rel = 1e-14; rel <= 1e-8 && !ok; rel *= 100) ok = factor(p, std::max(reg, rel * dmax));
    }
    if (!ok) {
      if (primal_infeasible(p, s, 1e3)) {
        finish(p, QpStatus::PrimalInfeasible);
        return result_;
      }
      set_message("Newton matrix not positive definite at iteration %d (regularisation %.1e): H not PSD or "
                  "equality rows dependent", it, reg);
      finish(p, QpStatus::NumericalFailure);
      return result_;
    }
    // Predictor.
    solve_newton(p, false, 0.0);
    const double t_aff = std::min(1.0, max_step());
    const double mu = num_ineq_ > 0 ? gap / num_ineq_ : 0.0;
    double sigma = 0.0;
    if (num_ineq_ > 0) {
      double gap_aff = 0;
      for (int i = 0; i < m_; ++i)
        gap_aff += mu_mask_[i] * (su_[i] + t_aff * dsu_[i]) * (zu_[i] + t_aff * dzu_[i]) +
                   ml_mask_[i] * (sl_[i] + t_aff * dsl_[i]) * (zl_[i] + t_aff * dzl_[i]);
      for (int i = 0; i < n_; ++i)
        gap_aff += mxu_mask_[i] * (sxu_[i] + t_aff * dsxu_[i]) * (zxu_[i] + t_aff * dzxu_[i]) +
                   mxl_mask_[i] * (sxl_[i] + t_aff * dsxl_[i]) * (zxl_[i] + t_aff * dzxl_[i]);
      const double ratio = std::clamp(gap_aff / std::max(gap, 1e-300), 0.0, 1.0);
      sigma = ratio * ratio * ratio;
      // Corrector (Mehrotra): second-order term and centring.
      dsu_a_ = dsu_; dzu_a_ = dzu_; dsl_a_ = dsl_; dzl_a_ = dzl_;
      dsxu_a_ = dsxu_; dzxu_a_ = dzxu_; dsxl_a_ = dsxl_; dzxl_a_ = dzxl_;
      solve_newton(p, true, sigma * mu);
      dsu_a_.setZero(); dzu_a_.setZero(); dsl_a_.setZero(); dzl_a_.setZero();
      dsxu_a_.setZero(); dzxu_a_.setZero(); dsxl_a_.setZero(); dzxl_a_.setZero();
    }
    const double t = std::min(1.0, s.step_fraction * max_step());
    if (!std::isfinite(t) || !dx_.allFinite()) {
      set_message("non-finite Newton direction at iteration %d", it);
      finish(p, QpStatus::NumericalFailure);
      return result_;
    }
    tiny_steps = t < 1e-8 ? tiny_steps + 1 : 0;
    if (tiny_steps >= 5) {
      set_message("step length collapsed (%.1e) at iteration %d: primal residual %.2e, dual residual %.2e", t, it,
                  pres / pscale, dres / dscale);
      finish(p, QpStatus::NumericalFailure);
      return result_;
    }
    x_ += t * dx_;
    if (meq_ > 0) y_ += t * dy_;
    su_ += t * dsu_; zu_ += t * dzu_; sl_ += t * dsl_; zl_ += t * dzl_;
    sxu_ += t * dsxu_; zxu_ += t * dzxu_; sxl_ += t * dsxl_; zxl_ += t * dzxl_;
    // Keep absent sides exactly neutral.
    for (int i = 0; i < m_; ++i) {
      if (mu_mask_[i] == 0) { su_[i] = 1; zu_[i] = 0; }
      if (ml_mask_[i] == 0) { sl_[i] = 1; zl_[i] = 0; }
    }
    for (int i = 0; i < n_; ++i) {
      if (mxu_mask_[i] == 0) { sxu_[i] = 1; zxu_[i] = 0; }
      if (mxl_mask_[i] == 0) { sxl_[i] = 1; zxl_[i] = 0; }
    }
  }
}

}  // namespace dieselmpc::hierarchicalmpc
