// One-step least squares with a bound on the spectral radius of the state matrix: the MPCs need ρ(A) < 1 at
// every grid point (their feedforward uses (I − A)⁻¹, their predictions Aᵏ), and a one-step fit of a first-order
// structure to a plant with more modes, or to a poorly excited point, can return ρ ≥ 1.
//
// The problem, for y_{k+1} = A x_k + B u_k (x of size 2):   min Σ‖y − A x − B u‖²  s.t.  ρ(A) ≤ r.
// B is concentrated out (for each A its LS optimum), which leaves a quadratic in A:
//     J(A) = J* + ‖(A − A*) S‖²_F,   S = M^{1/2},  M = X_⊥ᵀ X_⊥,  X_⊥ = the state regressors orthogonal to the
// input regressors, A* the unconstrained optimum. When ρ(A*) > r the constrained optimum lies on the boundary
// of the Jury region {ρ(A) ≤ r} of a 2×2 matrix, which is the union of three surfaces:
//     an eigenvalue at +r, the other in [−r, r]:  A = rI − a bᵀ  → a 1-D search over the direction of b, with a
//                                                                   in closed form for each direction
//     an eigenvalue at −r: likewise
//     a complex pair on |z| = r:  det A = r²      → nearest matrix of given determinant to A* S (its singular
//                                                   vectors kept, the singular values from a quartic)
// Each candidate is checked for ρ(A) ≤ r and the cheapest feasible one is taken; B is then re-fitted. If none is
// feasible (a degenerate state regressor), A* is scaled to radius r, which always is.
#pragma once

#include <Eigen/Dense>

namespace dieselmpc::identify {

struct StableLsResult {
  Eigen::MatrixXd theta;          // ny × np, [A B] as in LsResult
  double radius_unconstrained = 0;
  double radius = 0;              // ρ(A) of theta
  bool constrained = false;       // the bound was active
  bool scaled = false;            // the fallback (A* scaled) was used
};

// phi = [x_k u_k] (N × (2 + nu)), y = x_{k+1} (N × 2), theta_ls the unconstrained solution. Input columns that
// are rank deficient get the minimum-norm solution (singular values below rank_tolerance · σ_max, after
// scaling the columns to unit RMS), as in one_step_least_squares. Requires 0 < r.
StableLsResult bound_spectral_radius(const Eigen::MatrixXd& phi, const Eigen::MatrixXd& y,
                                     const Eigen::MatrixXd& theta_ls, double r, double rank_tolerance);

}  // namespace dieselmpc::identify
