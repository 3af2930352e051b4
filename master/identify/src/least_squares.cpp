#include "dieselmpc/identify/least_squares.hpp"

#include "dieselmpc/identify/stable_least_squares.hpp"
#include "dieselmpc/signals/signals.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

namespace dieselmpc::identify {

namespace {
double stddev(const Eigen::VectorXd& v) {
  const double m = v.mean();
  return std::sqrt((v.array() - m).square().sum() / static_cast<double>(v.size()));
}

void check_finite(const Eigen::MatrixXd& m, const char* what) {
  if (!m.allFinite()) throw std::invalid_argument(std::string("identification data '") + what + "' is not finite");
}

// The LS solution under the spectral-radius bound of the options, with its one-step RMS residuals.
Eigen::MatrixXd bounded(const Eigen::MatrixXd& phi, const Eigen::MatrixXd& y, const LsResult& ls, const LsOptions& o,
                        bool& stabilized, double& radius_unconstrained, Eigen::Vector2d& rms) {
  Eigen::MatrixXd theta = ls.theta;
  radius_unconstrained = hierarchicalmpc::spectral_radius(Eigen::Matrix2d(ls.theta.leftCols<2>()));
  stabilized = false;
  if (std::isfinite(o.max_spectral_radius)) {
    const StableLsResult s = bound_spectral_radius(phi, y, ls.theta, o.max_spectral_radius, o.rank_tolerance);
    theta = s.theta;
    stabilized = s.constrained;
  }
  const Eigen::MatrixXd e = y - phi * theta.transpose();
  rms = (e.colwise().squaredNorm() / static_cast<double>(e.rows())).cwiseSqrt().transpose();
  return theta;
}
}  // namespace

LsResult one_step_least_squares(const Eigen::MatrixXd& phi, const Eigen::MatrixXd& y, const LsOptions& o) {
  if (phi.rows() != y.rows()) throw std::invalid_argument("least squares: regressor and target rows differ");
  if (phi.rows() < phi.cols())
    throw std::invalid_argument("least squares: " + std::to_string(phi.rows()) + " samples for " +
                                std::to_string(phi.cols()) + " regressors");
  check_finite(phi, "regressor");
  check_finite(y, "target");
  const Eigen::Index np = phi.cols();
  Eigen::VectorXd scale(np);
  for (Eigen::Index c = 0; c < np; ++c) {
    const double r = std::sqrt(phi.col(c).squaredNorm() / static_cast<double>(phi.rows()));
    scale(c) = r > 0 ? r : 1.0;
  }
  const Eigen::MatrixXd ps = phi * scale.cwiseInverse().asDiagonal();
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(ps, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Eigen::VectorXd& s = svd.singularValues();
  const double smax = s(0);
  LsResult r;
  r.rank = 0;
  Eigen::VectorXd sinv = Eigen::VectorXd::Zero(np);
  for (Eigen::Index k = 0; k < np; ++k)
    if (smax > 0 && s(k) > o.rank_tolerance * smax) {
      sinv(k) = 1.0 / s(k);
      ++r.rank;
    }
  const double smin = s(np - 1);
  r.condition = (r.rank == np && smin > 0) ? smax / smin : std::numeric_limits<double>::infinity();
  r.ill_conditioned = !(r.condition <= o.max_condition);
  // θ_scaled^T = V Σ⁺ Uᵀ Y, then undo the column scaling.
  const Eigen::MatrixXd theta_s_t = svd.matrixV() * sinv.asDiagonal() * svd.matrixU().transpose() * y;
  r.theta = (scale.cwiseInverse().asDiagonal() * theta_s_t).transpose();
  const Eigen::MatrixXd e = y - phi * r.theta.transpose();
  r.rms = (e.colwise().squaredNorm() / static_cast<double>(e.rows())).cwiseSqrt().transpose();
  return r;
}

namespace {
// The record in the model's state coordinates (x, x_ss and the holds' differences mapped; inputs unchanged).
EmissionsRecord in_state_coordinates(const EmissionsRecord& r, const hierarchicalmpc::EmissionsStateMap& map) {
  EmissionsRecord s = r;
  for (Eigen::Index k = 0; k < s.x.rows(); ++k)
    for (int i = 0; i < 2; ++i) s.x(k, i) = map.to_state(i, r.x(k, i));
  s.x_ss = map.to_state(r.x_ss);
  if (r.hold_dX) {
    if (!r.hold_X_low) throw std::invalid_argument("emissions record: a log state needs the holds' levels (hold_X_low)");
    for (int c = 0; c < 3; ++c)
      for (int i = 0; i < 2; ++i) {
        const double lo = (*r.hold_X_low)(i, c), hi = lo + (*r.hold_dX)(i, c);
        (*s.hold_dX)(i, c) = map.to_state(i, hi) - map.to_state(i, lo);
        (*s.hold_X_low)(i, c) = map.to_state(i, lo);
      }
  }
  return s;
}
}  // namespace

EmissionsFit fit_emissions(const EmissionsRecord& rec_physical, const LsOptions& o) {
  check_finite(rec_physical.x, "NOx/soot");
  const EmissionsRecord rec =
      o.emissions_state.linear() ? rec_physical : in_state_coordinates(rec_physical, o.emissions_state);
  const Eigen::Index N = rec.x.rows() - 1;
  if (rec.x.cols() != 2 || rec.u.cols() != 3 || N < 1 || rec.u.rows() < N)
    throw std::invalid_argument("emissions record: x must be (N+1) x 2 and u at least N x 3");
  check_finite(rec.x, "NOx/soot");
  check_finite(rec.u, "p_im/chi_egr/w_inj");
  EmissionsFit f;
  static const char* xn[] = {signals::NOx, signals::soot};
  static const char* un[] = {signals::p_im, signals::chi_egr, signals::w_inj};
  auto sigma_of = [&](const Eigen::VectorXd& v, double ss, const char* name) {
    double s = stddev(v);
    const double floor = 1e-9 * std::max(1.0, std::abs(ss));
    if (!(s > floor)) {
      char b[160];
      std::snprintf(b, sizeof b, "%s did not move (sigma %.3g); sigma set to %.3g", name, s, floor);
      f.notes.push_back(b);
      s = floor;
    }
    return s;
  };
  auto& m = f.model;
  m.state = o.emissions_state;
  m.x_ss = rec.x_ss;
  m.u_ss = rec.u_ss;
  for (int i = 0; i < 2; ++i) m.sigma_x(i) = sigma_of(rec.x.col(i), rec.x_ss(i), xn[i]);
  for (int i = 0; i < 3; ++i) m.sigma_u(i) = sigma_of(rec.u.col(i).head(N), rec.u_ss(i), un[i]);
  Eigen::MatrixXd xt(N + 1, 2), phi(N, 5);
  for (Eigen::Index k = 0; k <= N; ++k)
    for (int i = 0; i < 2; ++i) xt(k, i) = (rec.x(k, i) - m.x_ss(i)) / m.sigma_x(i);
  for (Eigen::Index k = 0; k < N; ++k) {
    phi(k, 0) = xt(k, 0);
    phi(k, 1) = xt(k, 1);
    for (int i = 0; i < 3; ++i) phi(k, 2 + i) = (rec.u(k, i) - m.u_ss(i)) / m.sigma_u(i);
  }
  const Eigen::MatrixXd y = xt.bottomRows(N);
  LsResult ls;
  Eigen::MatrixXd theta;
  if (rec.hold_dX && rec.hold_dU) {
    // Steady-state gains in normalised units from the holds, G̃ dŨ = dX̃, by a truncated pseudo-inverse: where the
    // airpath moves p_im and chi_egr together (low speed), their split is not determined and gets no gain.
    Eigen::Matrix3d dU = m.sigma_u.cwiseInverse().asDiagonal() * (*rec.hold_dU);
    Eigen::Matrix<double, 2, 3> dX = m.sigma_x.cwiseInverse().asDiagonal() * (*rec.hold_dX);
    // Tip-in holds: each pair's move scaled to unit length first, so that the truncation judges how parallel the
    // moves are, not how large (they move p_im and chi_egr ten times further than the fuel pair, whose direction
    // would otherwise fall under the tolerance). A move shorter than hold_move_min_sigma_u (in units of the record's
    // σ_u) is a pair that did not move the inputs (EGR already closed at the baseline): it is dropped, not blown up.
    for (int c = 0; c < 3 && rec.hold_moves_equalized; ++c) {
      const double len = dU.col(c).norm();
      const double scale = len > o.hold_move_min_sigma_u ? 1.0 / len : 0.0;
      dU.col(c) *= scale;
      dX.col(c) *= scale;
    }
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(dU, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Eigen::Vector3d sinv = Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k)
      if (svd.singularValues()(k) > o.hold_gain_rel_tolerance * svd.singularValues()(0)) {
        sinv(k) = 1.0 / svd.singularValues()(k);
        ++f.gain_rank;
      }
    const Eigen::Matrix<double, 2, 3> G = dX * svd.matrixV() * sinv.asDiagonal() * svd.matrixU().transpose();
    const Eigen::MatrixXd Gu = phi.rightCols<3>() * G.transpose();
    const Eigen::MatrixXd xi = phi.leftCols<2>() - Gu, eta = y - Gu;
    ls = one_step_least_squares(xi, eta, o);
    Eigen::Vector2d rms_xi;
    const Eigen::Matrix2d A = bounded(xi, eta, ls, o, f.stabilized, f.spectral_radius_unconstrained, rms_xi);
    theta.resize(2, 5);
    theta << A, (Eigen::Matrix2d::Identity() - A) * G;
    const Eigen::MatrixXd e = y - phi * theta.transpose();
    f.rms = (e.colwise().squaredNorm() / static_cast<double>(e.rows())).cwiseSqrt().transpose();
    f.gains_from_steady_state = true;
  } else {
    ls = one_step_least_squares(phi, y, o);
    theta = bounded(phi, y, ls, o, f.stabilized, f.spectral_radius_unconstrained, f.rms);
  }
  m.A = theta.leftCols<2>();
  m.B = theta.rightCols<3>();
  f.condition = ls.condition;
  f.rank = ls.rank;
  f.ill_conditioned = ls.ill_conditioned;
  f.spectral_radius = hierarchicalmpc::spectral_radius(m.A);
  f.unstable = !(f.spectral_radius < 1.0);
  return f;
}

AirpathFit fit_airpath(const AirpathRecord& rec, const LsOptions& o) {
  const Eigen::Index N = rec.z.rows() - 1;
  if (rec.z.cols() != 2 || rec.v.cols() != 2 || N < 1 || rec.v.rows() < N || rec.w.size() < N)
    throw std::invalid_argument("airpath record: z must be (N+1) x 2, v at least N x 2 and w at least N");
  check_finite(rec.z, "p_im/chi_egr");
  check_finite(rec.v, "u_egr/u_vgt");
  check_finite(rec.w, signals::w_inj);
  AirpathFit f;
  Eigen::MatrixXd phi(N, 5), y(N, 2);
  for (Eigen::Index k = 0; k < N; ++k) {
    phi(k, 0) = rec.z(k, 0) - rec.z_ss(0);
    phi(k, 1) = rec.z(k, 1) - rec.z_ss(1);
    phi(k, 2) = rec.v(k, 0) - rec.v_ss(0);
    phi(k, 3) = rec.v(k, 1) - rec.v_ss(1);
    phi(k, 4) = rec.w(k) - rec.w_ss;
    y(k, 0) = rec.z(k + 1, 0) - rec.z_ss(0);
    y(k, 1) = rec.z(k + 1, 1) - rec.z_ss(1);
  }
  static const char* names[] = {signals::p_im, signals::chi_egr, signals::u_egr, signals::u_vgt, signals::w_inj};
  for (int c = 0; c < 5; ++c)
    if (phi.col(c).cwiseAbs().maxCoeff() == 0.0) f.notes.push_back(std::string(names[c]) + " did not move");
  auto& m = f.model;
  Eigen::MatrixXd theta(2, 5);
  if (rec.G_ss) {
    if (!rec.G_ss->allFinite()) throw std::invalid_argument("airpath record: steady-state gains are not finite");
    const Eigen::Matrix<double, 2, 3>& G = *rec.G_ss;
    const Eigen::MatrixXd Gu = phi.rightCols<3>() * G.transpose();  // static response to the inputs
    const Eigen::MatrixXd xi = phi.leftCols<2>() - Gu, eta = y - Gu;
    const LsResult ls = one_step_least_squares(xi, eta, o);
    Eigen::Vector2d rms_xi;
    const Eigen::MatrixXd a = bounded(xi, eta, ls, o, f.stabilized, f.spectral_radius_unconstrained, rms_xi);
    const Eigen::Matrix2d A = a;
    theta << A, (Eigen::Matrix2d::Identity() - A) * G;
    f.condition = ls.condition;
    f.rank = ls.rank;
    f.ill_conditioned = ls.ill_conditioned;
    f.gains_from_steady_state = true;
    const Eigen::MatrixXd e = y - phi * theta.transpose();
    f.rms = (e.colwise().squaredNorm() / static_cast<double>(e.rows())).cwiseSqrt().transpose();
  } else {
    const LsResult ls = one_step_least_squares(phi, y, o);
    theta = bounded(phi, y, ls, o, f.stabilized, f.spectral_radius_unconstrained, f.rms);
    f.condition = ls.condition;
    f.rank = ls.rank;
    f.ill_conditioned = ls.ill_conditioned;
  }
  m.A = theta.leftCols<2>();
  m.B = theta.middleCols<2>(2);
  m.B_f = theta.col(4);
  m.z_ss = rec.z_ss;
  m.v_ss = rec.v_ss;
  m.w_inj_ss_mg = rec.w_ss;
  f.spectral_radius = hierarchicalmpc::spectral_radius(m.A);
  f.unstable = !(f.spectral_radius < 1.0);
  return f;
}

std::vector<double> default_soot_lambda_knots() {
  std::vector<double> k;
  for (int i = 10; i <= 20; ++i) k.push_back(i / 10.0);
  for (double v : {2.25, 2.5, 3.0, 3.5, 4.0, 5.0, 6.0, 8.0, 10.0, 15.0}) k.push_back(v);
  return k;
}

std::vector<double> default_nox_egr_knots() {
  return {-30, -20, -15, -10, -7, -5, -3, -2, -1, 0, 1, 2, 3, 5, 10, 25};
}

SootLambdaFit fit_soot_lambda_curve(const std::vector<double>& lambda, const std::vector<double>& soot_pct,
                                    const std::vector<double>& knots_in, std::size_t min_samples) {
  if (lambda.size() != soot_pct.size()) throw std::invalid_argument("soot lambda fit: lambda and soot sizes differ");
  for (std::size_t k = 0; k < lambda.size(); ++k)
    if (!std::isfinite(lambda[k]) || !std::isfinite(soot_pct[k]))
      throw std::invalid_argument("soot lambda fit: sample " + std::to_string(k) + " is not finite");
  for (std::size_t k = 0; k < knots_in.size(); ++k)
    if (!std::isfinite(knots_in[k]) || (k > 0 && !(knots_in[k] > knots_in[k - 1])))
      throw std::invalid_argument("soot lambda fit: knots must be finite and strictly increasing");
  SootLambdaFit out;
  // Drop knots whose support holds too few samples (repeat: dropping one widens its neighbours' support).
  std::vector<double> knots = knots_in;
  for (bool changed = true; changed && knots.size() >= 2;) {
    changed = false;
    for (std::size_t i = 0; i < knots.size(); ++i) {
      const double lo = i == 0 ? -INFINITY : knots[i - 1], hi = i + 1 == knots.size() ? INFINITY : knots[i + 1];
      std::size_t n = 0;
      for (double l : lambda) n += l > lo && l < hi;
      if (n < min_samples) {
        out.dropped_knots.push_back(knots[i]);
        knots.erase(knots.begin() + static_cast<std::ptrdiff_t>(i));
        changed = true;
        break;
      }
    }
  }
  if (knots.size() < 2) throw std::invalid_argument("soot lambda fit: fewer than two knots have data");
  std::sort(out.dropped_knots.begin(), out.dropped_knots.end());
  // Hat basis: soot(λ) = Σ_i c_i φ_i(λ), φ_i the linear interpolation weight of knot i (clamped at the ends).
  const Eigen::Index n = static_cast<Eigen::Index>(lambda.size()), m = static_cast<Eigen::Index>(knots.size());
  Eigen::MatrixXd X = Eigen::MatrixXd::Zero(n, m);
  Eigen::VectorXd y(n);
  for (Eigen::Index r = 0; r < n; ++r) {
    const double l = lambda[static_cast<std::size_t>(r)];
    y[r] = soot_pct[static_cast<std::size_t>(r)];
    if (!(l > knots.front())) X(r, 0) = 1;
    else if (l >= knots.back()) X(r, m - 1) = 1;
    else {
      const auto i = static_cast<Eigen::Index>(std::upper_bound(knots.begin(), knots.end(), l) - knots.begin()) - 1;
      const double f = (l - knots[static_cast<std::size_t>(i)]) / (knots[static_cast<std::size_t>(i) + 1] - knots[static_cast<std::size_t>(i)]);
      X(r, i) = 1 - f;
      X(r, i + 1) = f;
    }
  }
  const Eigen::VectorXd c = X.colPivHouseholderQr().solve(y);
  out.curve.lambda = knots;
  out.curve.soot_pct.assign(c.data(), c.data() + m);
  out.samples = lambda.size();
  out.rms_pct = std::sqrt((X * c - y).squaredNorm() / static_cast<double>(std::max<Eigen::Index>(n, 1)));
  return out;
}

}  // namespace dieselmpc::identify
