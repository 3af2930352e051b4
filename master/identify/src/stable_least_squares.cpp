#include "dieselmpc/identify/stable_least_squares.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

#include "dieselmpc/lpv/lpv_table.hpp"

namespace dieselmpc::identify {

namespace {
// Minimum-norm LS solution Z of U Z ≈ R (columns of U scaled to unit RMS first, as in one_step_least_squares).
Eigen::MatrixXd min_norm_solve(const Eigen::MatrixXd& U, const Eigen::MatrixXd& R, double tol) {
  if (U.cols() == 0) return Eigen::MatrixXd::Zero(0, R.cols());
  Eigen::VectorXd scale(U.cols());
  for (Eigen::Index c = 0; c < U.cols(); ++c) {
    const double s = std::sqrt(U.col(c).squaredNorm() / static_cast<double>(U.rows()));
    scale(c) = s > 0 ? s : 1.0;
  }
  const Eigen::MatrixXd Us = U * scale.cwiseInverse().asDiagonal();
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(Us, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Eigen::VectorXd& s = svd.singularValues();
  Eigen::VectorXd sinv = Eigen::VectorXd::Zero(s.size());
  for (Eigen::Index k = 0; k < s.size(); ++k)
    if (s(0) > 0 && s(k) > tol * s(0)) sinv(k) = 1.0 / s(k);
  return scale.cwiseInverse().asDiagonal() * (svd.matrixV() * sinv.asDiagonal() * svd.matrixU().transpose() * R);
}

// The cheapest A with the real eigenvalue e (|e| = r) and its other eigenvalue in [−r, r]: A = eI − a bᵀ with
// b = (cos θ, sin θ). For a fixed θ the cost ‖(C* − a bᵀ) S‖², C* = eI − A*, is quadratic in a, minimised by
// a = C* M b / (bᵀ M b); the other eigenvalue is e − bᵀa. That leaves a search over θ ∈ [0, π): a grid, then
// three zooms around the best feasible angle.
bool best_with_real_eigenvalue(const Eigen::Matrix2d& A_ls, const Eigen::Matrix2d& M, const Eigen::Matrix2d& S,
                               double e, double r, Eigen::Matrix2d& best) {
  const Eigen::Matrix2d C = e * Eigen::Matrix2d::Identity() - A_ls;
  double best_cost = std::numeric_limits<double>::infinity(), best_th = 0;
  auto eval = [&](double th) {
    const Eigen::Vector2d b(std::cos(th), std::sin(th));
    const Eigen::Vector2d a = C * M * b / b.dot(M * b);
    if (std::abs(e - b.dot(a)) > r) return;
    const double c = ((C - a * b.transpose()) * S).squaredNorm();
    if (c < best_cost) {
      best_cost = c;
      best_th = th;
      best = e * Eigen::Matrix2d::Identity() - a * b.transpose();
    }
  };
  const double pi = 3.14159265358979323846;
  const int n = 720;
  for (int k = 0; k < n; ++k) eval(pi * k / n);
  double span = pi / n;
  for (int zoom = 0; zoom < 3 && std::isfinite(best_cost); ++zoom, span /= 50) {
    const double c = best_th;
    for (int k = -100; k <= 100; ++k) eval(c + span * k / 50.0);
  }
  return std::isfinite(best_cost);
}

// Nearest matrices to T with det = c: T = U diag(s) Vᵀ, X = U diag(t) Vᵀ with t1 t2 = c / (det U det V).
// Stationary t1 solve t⁴ − s1 t³ + s2 k t − k² = 0 (k = t1 t2); every real root is returned as a candidate.
std::vector<Eigen::Matrix2d> nearest_with_determinant(const Eigen::Matrix2d& T, double c) {
  Eigen::JacobiSVD<Eigen::Matrix2d> svd(T, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector2d s = svd.singularValues();
  const double k = c / (svd.matrixU().determinant() * svd.matrixV().determinant());
  Eigen::Matrix4d comp = Eigen::Matrix4d::Zero();  // companion matrix of t⁴ + a3 t³ + a2 t² + a1 t + a0
  const double a[4] = {-k * k, s(1) * k, 0.0, -s(0)};
  for (int i = 1; i < 4; ++i) comp(i, i - 1) = 1.0;
  for (int i = 0; i < 4; ++i) comp(i, 3) = -a[i];
  const Eigen::Vector4cd roots = comp.eigenvalues();
  const double scale = std::max({s(0), std::sqrt(std::abs(k)), 1e-300});
  std::vector<Eigen::Matrix2d> out;
  for (int i = 0; i < 4; ++i) {
    if (std::abs(roots(i).imag()) > 1e-7 * scale) continue;
    double t = roots(i).real();
    for (int it = 0; it < 3; ++it) {  // Newton polish of the companion root
      const double p = ((t - s(0)) * t * t * t) + s(1) * k * t - k * k;
      const double dp = 4 * t * t * t - 3 * s(0) * t * t + s(1) * k;
      if (dp == 0) break;
      t -= p / dp;
    }
    if (t == 0 || !std::isfinite(t)) continue;
    out.push_back(svd.matrixU() * Eigen::Vector2d(t, k / t).asDiagonal() * svd.matrixV().transpose());
  }
  return out;
}
}  // namespace

StableLsResult bound_spectral_radius(const Eigen::MatrixXd& phi, const Eigen::MatrixXd& y,
                                     const Eigen::MatrixXd& theta_ls, double r, double rank_tolerance) {
  if (!(r > 0)) throw std::invalid_argument("spectral-radius bound must be > 0");
  if (phi.cols() < 2 || y.cols() != 2 || theta_ls.rows() != 2 || theta_ls.cols() != phi.cols() || phi.rows() != y.rows())
    throw std::invalid_argument("spectral-radius bound: needs 2 states, phi = [x u], y = x_next, theta 2 x np");
  StableLsResult res;
  res.theta = theta_ls;
  const Eigen::Matrix2d A_ls = theta_ls.leftCols<2>();
  res.radius_unconstrained = res.radius = hierarchicalmpc::spectral_radius(A_ls);
  if (res.radius <= r) return res;
  res.constrained = true;

  const Eigen::MatrixXd X = phi.leftCols(2), U = phi.rightCols(phi.cols() - 2);
  const Eigen::MatrixXd X_perp = X - U * min_norm_solve(U, X, rank_tolerance);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(X_perp.transpose() * X_perp);
  const Eigen::Vector2d ev = es.eigenvalues();

  Eigen::Matrix2d A = A_ls * (r / res.radius);  // the fallback: always feasible
  res.scaled = true;
  if (ev(0) > 1e-12 * std::max(ev(1), 1e-300)) {
    const Eigen::Matrix2d S = es.eigenvectors() * ev.cwiseSqrt().asDiagonal() * es.eigenvectors().transpose();
    const Eigen::Matrix2d S_inv = es.eigenvectors() * ev.cwiseSqrt().cwiseInverse().asDiagonal() * es.eigenvectors().transpose();
    auto cost = [&](const Eigen::Matrix2d& Ac) { return ((Ac - A_ls) * S).squaredNorm(); };
    std::vector<Eigen::Matrix2d> cand;
    for (double e : {r, -r}) {
      Eigen::Matrix2d Ae;
      if (best_with_real_eigenvalue(A_ls, S * S, S, e, r, Ae)) cand.push_back(Ae);
    }
    for (const auto& T : nearest_with_determinant(A_ls * S, r * r * S.determinant())) cand.push_back(T * S_inv);
    double best = std::numeric_limits<double>::infinity();
    for (const auto& Ac : cand) {
      if (!Ac.allFinite() || hierarchicalmpc::spectral_radius(Ac) > r * (1 + 1e-9)) continue;
      const double c = cost(Ac);
      if (c < best) {
        best = c;
        A = Ac;
        res.scaled = false;
      }
    }
  }
  res.theta.leftCols<2>() = A;
  if (U.cols() > 0) res.theta.rightCols(U.cols()) = min_norm_solve(U, y - X * A.transpose(), rank_tolerance).transpose();
  res.radius = hierarchicalmpc::spectral_radius(A);
  return res;
}

}  // namespace dieselmpc::identify
