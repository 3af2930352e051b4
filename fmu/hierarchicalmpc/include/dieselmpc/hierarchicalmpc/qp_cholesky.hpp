#pragma once
// The dense Cholesky kernels of QpSolver (qp_solver.cpp), exposed for their tests against a direct
// factorisation. Column-major n × n storage; only the lower triangle is read or written; inv_diag holds the
// reciprocals of the factor's diagonal (what the solves multiply by).
namespace dieselmpc::hierarchicalmpc::detail {

// A = L Lᵀ in place. False on a pivot ≤ 0 (A not numerically positive definite), as Eigen's LLT.
bool cholesky_lower_in_place(double* a, int n, double* inv_diag);

// v ← (L Lᵀ)⁻¹ v.
void cholesky_solve_in_place(const double* L, const double* inv_diag, int n, double* v);

// L Lᵀ ± w wᵀ = L' L'ᵀ in place (sign > 0: update, sign < 0: downdate), by plane (hyperbolic) rotations down the
// columns from `first` (w's entries before it must be zero). w is overwritten. A downdate whose pivot keeps less
// than min_pivot_ratio of its old square (the result singular or cancelled to a few digits, where a fresh
// factorisation of the new matrix is the accurate one) returns false and leaves L partly updated: the caller
// refactorises.
bool cholesky_rank_one_in_place(double* L, double* inv_diag, int n, double* w, int first, double sign,
                                double min_pivot_ratio);

}  // namespace dieselmpc::hierarchicalmpc::detail
