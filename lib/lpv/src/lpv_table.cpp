#include "dieselmpc/lpv/lpv_table.hpp"

#include <algorithm>
#include <limits>
#include <cmath>
#include <complex>
#include <sstream>

namespace dieselmpc::hierarchicalmpc {

double spectral_radius(const Eigen::Matrix2d& A) {
  // Eigenvalues of a 2×2 matrix in closed form: λ = tr/2 ± √(tr²/4 − det).
  const double tr = A.trace(), det = A.determinant();
  const std::complex<double> disc = std::sqrt(std::complex<double>(tr * tr / 4 - det, 0.0));
  return std::max(std::abs(tr / 2 + disc), std::abs(tr / 2 - disc));
}

namespace {
void check_axis(const std::vector<double>& v, const char* name) {
  if (v.empty()) throw LpvError(std::string("LPV grid axis ") + name + " is empty");
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (!std::isfinite(v[i]))
      throw LpvError(std::string("LPV grid axis ") + name + " value " + std::to_string(i) + " is not finite");
    if (i > 0 && !(v[i] > v[i - 1]))
      throw LpvError(std::string("LPV grid axis ") + name + " is not strictly increasing at index " +
                     std::to_string(i));
  }
}

template <class M>
M lerp4(const M& a00, const M& a01, const M& a10, const M& a11, double wi, double wj) {
  return (1 - wi) * ((1 - wj) * a00 + wj * a01) + wi * ((1 - wj) * a10 + wj * a11);
}

// Cell [k, k+1] containing v (clamped) and the weight of k+1.
void locate(const std::vector<double>& axis, double v, int& k0, int& k1, double& w) {
  const int n = static_cast<int>(axis.size());
  if (n == 1 || !(v > axis.front())) {  // also catches NaN: clamps to the first point
    k0 = k1 = 0;
    w = 0;
    return;
  }
  if (v >= axis.back()) {
    k0 = k1 = n - 1;
    w = 0;
    return;
  }
  k1 = static_cast<int>(std::upper_bound(axis.begin(), axis.end(), v) - axis.begin());
  k0 = k1 - 1;
  w = (v - axis[k0]) / (axis[k1] - axis[k0]);
}
}  // namespace

LpvTable::LpvTable(std::vector<double> N_e_rpm, std::vector<double> w_inj_mg)
    : N_e_rpm_(std::move(N_e_rpm)), w_inj_mg_(std::move(w_inj_mg)) {
  check_axis(N_e_rpm_, "N_e_rpm");
  check_axis(w_inj_mg_, "w_inj_mg");
  points_.resize(N_e_rpm_.size() * w_inj_mg_.size());
  for (int i = 0; i < num_speeds(); ++i)
    for (int j = 0; j < num_fuels(); ++j) point(i, j).airpath.w_inj_ss_mg = w_inj_mg_[j];
}

LpvPoint& LpvTable::point(int i, int j) {
  if (i < 0 || i >= num_speeds() || j < 0 || j >= num_fuels())
    throw LpvError("LPV point (" + std::to_string(i) + ", " + std::to_string(j) + ") outside the " +
                   std::to_string(num_speeds()) + " x " + std::to_string(num_fuels()) + " grid");
  return points_[static_cast<std::size_t>(i) * w_inj_mg_.size() + j];
}
const LpvPoint& LpvTable::point(int i, int j) const { return const_cast<LpvTable*>(this)->point(i, j); }

LpvTable::Weights LpvTable::weights(double N_e_rpm, double w_inj_mg) const {
  if (points_.empty()) throw LpvError("LPV table is empty (no grid)");
  Weights w{};
  locate(N_e_rpm_, N_e_rpm, w.i0, w.i1, w.wi);
  locate(w_inj_mg_, w_inj_mg, w.j0, w.j1, w.wj);
  return w;
}

EmissionsLpvModel LpvTable::emissions_at(double N_e_rpm, double w_inj_mg) const {
  const Weights w = weights(N_e_rpm, w_inj_mg);
  const auto& p00 = point(w.i0, w.j0).emissions;
  const auto& p01 = point(w.i0, w.j1).emissions;
  const auto& p10 = point(w.i1, w.j0).emissions;
  const auto& p11 = point(w.i1, w.j1).emissions;
  EmissionsLpvModel m;
  m.A = lerp4(p00.A, p01.A, p10.A, p11.A, w.wi, w.wj);
  m.B = lerp4(p00.B, p01.B, p10.B, p11.B, w.wi, w.wj);
  m.x_ss = lerp4(p00.x_ss, p01.x_ss, p10.x_ss, p11.x_ss, w.wi, w.wj);
  m.sigma_x = lerp4(p00.sigma_x, p01.sigma_x, p10.sigma_x, p11.sigma_x, w.wi, w.wj);
  m.u_ss = lerp4(p00.u_ss, p01.u_ss, p10.u_ss, p11.u_ss, w.wi, w.wj);
  m.sigma_u = lerp4(p00.sigma_u, p01.sigma_u, p10.sigma_u, p11.sigma_u, w.wi, w.wj);
  m.state = p00.state;
  if (soot_lambda) {
    m.lambda_ss = lambda_ss_at(N_e_rpm, w_inj_mg);
    m.soot_lambda = soot_lambda;
  }
  m.nox_egr = nox_egr;
  return m;
}

double LpvTable::lambda_ss_at(double N_e_rpm, double w_inj_mg) const {
  const Weights w = weights(N_e_rpm, w_inj_mg);
  return lerp4(point(w.i0, w.j0).emissions.lambda_ss, point(w.i0, w.j1).emissions.lambda_ss,
               point(w.i1, w.j0).emissions.lambda_ss, point(w.i1, w.j1).emissions.lambda_ss, w.wi, w.wj);
}

const EmissionsStateMap& LpvTable::emissions_state() const {
  static const EmissionsStateMap kLinear{};
  return num_speeds() > 0 && num_fuels() > 0 ? point(0, 0).emissions.state : kLinear;
}

AirpathLpvModel LpvTable::airpath_at(double N_e_rpm, double w_inj_mg) const {
  const Weights w = weights(N_e_rpm, w_inj_mg);
  const auto& p00 = point(w.i0, w.j0).airpath;
  const auto& p01 = point(w.i0, w.j1).airpath;
  const auto& p10 = point(w.i1, w.j0).airpath;
  const auto& p11 = point(w.i1, w.j1).airpath;
  AirpathLpvModel m;
  m.A = lerp4(p00.A, p01.A, p10.A, p11.A, w.wi, w.wj);
  m.B = lerp4(p00.B, p01.B, p10.B, p11.B, w.wi, w.wj);
  m.B_f = lerp4(p00.B_f, p01.B_f, p10.B_f, p11.B_f, w.wi, w.wj);
  m.z_ss = lerp4(p00.z_ss, p01.z_ss, p10.z_ss, p11.z_ss, w.wi, w.wj);
  m.v_ss = lerp4(p00.v_ss, p01.v_ss, p10.v_ss, p11.v_ss, w.wi, w.wj);
  m.w_inj_ss_mg = (1 - w.wj) * w_inj_mg_[w.j0] + w.wj * w_inj_mg_[w.j1];
  return m;
}

std::vector<std::pair<int, int>> LpvTable::unstable_points(double threshold) const {
  std::vector<std::pair<int, int>> out;
  for (int i = 0; i < num_speeds(); ++i)
    for (int j = 0; j < num_fuels(); ++j) {
      const LpvPoint& p = point(i, j);
      if (spectral_radius(p.emissions.A) >= threshold || spectral_radius(p.airpath.A) >= threshold) out.emplace_back(i, j);
    }
  return out;
}

void LpvTable::update_spectral_radii() {
  for (auto& p : points_) {
    p.fit.emissions_spectral_radius = spectral_radius(p.emissions.A);
    p.fit.airpath_spectral_radius = spectral_radius(p.airpath.A);
  }
}

double SootLambdaCurve::at(double l) const {
  if (lambda.empty()) return 0;
  if (std::isnan(l)) return l;  // no knot: a NaN abscissa (a missing measurement) stays NaN
  if (!(l > lambda.front())) return soot_pct.front();
  if (l >= lambda.back()) return soot_pct.back();
  const auto k = static_cast<std::size_t>(std::upper_bound(lambda.begin(), lambda.end(), l) - lambda.begin()) - 1;
  return soot_pct[k] + (soot_pct[k + 1] - soot_pct[k]) * (l - lambda[k]) / (lambda[k + 1] - lambda[k]);
}

double SootLambdaCurve::slope(double l) const {
  if (std::isnan(l)) return l;  // upper_bound would find no segment
  if (lambda.size() < 2 || l < lambda.front() || l >= lambda.back()) return 0;
  const auto k = static_cast<std::size_t>(std::upper_bound(lambda.begin(), lambda.end(), l) - lambda.begin()) - 1;
  return (soot_pct[k + 1] - soot_pct[k]) / (lambda[k + 1] - lambda[k]);
}

double lambda_estimate(const EmissionsLpvModel& m, const Eigen::Vector3d& u, Eigen::Vector3d* grad) {
  if (!(m.lambda_ss > 0)) throw LpvError("lambda_estimate: the model has no lambda_ss (format 3)");
  if (!u.allFinite()) {
    // A missing airpath measurement or fuel: no estimate (the clamps below would pass a NaN as a bound's value).
    if (grad) grad->setConstant(std::numeric_limits<double>::quiet_NaN());
    return std::numeric_limits<double>::quiet_NaN();
  }
  const double l_ss = m.lambda_ss, chi_ss = m.u_ss[1] / 100, chi = std::clamp(u[1] / 100, 0.0, 1.0);
  const double p = std::max(u[0], 1e-6), w = std::max(u[2], 1e-6);
  const double la = l_ss * l_ss / std::max(l_ss - chi_ss, 1e-6) * (p / m.u_ss[0]) * (m.u_ss[2] / w);
  const double d2 = la * la - 4 * la * chi;
  const double d = std::sqrt(std::max(d2, 0.0));
  if (grad) {
    // dλ̂/dλ_air = (1 + (λ_air − 2χ)/D)/2, dλ̂/dχ = −λ_air/D; λ_air ∝ p_im / w_inj. Where D → 0 (EGR rates the estimate
    // does not hold) no gradient.
    if (d2 > 1e-12) {
      const double dl_dla = 0.5 * (1 + (la - 2 * chi) / d), dl_dchi = -la / d;
      *grad << dl_dla * la / p, (u[1] > 0 && u[1] < 100) ? dl_dchi / 100 : 0.0, -dl_dla * la / w;
    } else {
      grad->setZero();
    }
  }
  return 0.5 * (la + d);
}

double soot_lambda_term(const EmissionsLpvModel& m, const Eigen::Vector3d& u, Eigen::Vector3d* grad) {
  if (!m.has_lambda_term()) {
    if (grad) grad->setZero();
    return 0;
  }
  Eigen::Vector3d dl;
  const double l = lambda_estimate(m, u, grad ? &dl : nullptr);
  if (grad) *grad = m.soot_lambda->slope(l) * dl;
  return m.soot_lambda->at(l) - m.soot_lambda->at(m.lambda_ss);
}

Eigen::Vector2d emissions_step(const EmissionsLpvModel& m, const Eigen::Vector2d& x, const Eigen::Vector3d& u) {
  const Eigen::Vector2d xn = (m.state.to_state(x) - m.x_ss).cwiseQuotient(m.sigma_x);
  const Eigen::Vector3d un = (u - m.u_ss).cwiseQuotient(m.sigma_u);
  return m.state.to_physical(Eigen::Vector2d(m.x_ss + m.sigma_x.cwiseProduct(m.A * xn + m.B * un)));
}

double nox_egr_term(const EmissionsLpvModel& m, const Eigen::Vector3d& u) {
  if (!m.nox_egr) return 0;
  return m.x_ss[0] * (m.nox_egr->at(u[1] - m.u_ss[1]) - m.nox_egr->at(0.0));
}

Eigen::Vector2d emissions_output(const EmissionsLpvModel& m, const Eigen::Vector2d& x, const Eigen::Vector3d& u_lambda) {
  return Eigen::Vector2d(x[0] + nox_egr_term(m, u_lambda), m.has_lambda_term() ? x[1] + soot_lambda_term(m, u_lambda) : x[1]);
}

void LpvTable::validate() const {
  check_axis(N_e_rpm_, "N_e_rpm");
  check_axis(w_inj_mg_, "w_inj_mg");
  // The two format-3 curves share a layout: at least 2 finite knots, the abscissae strictly increasing.
  auto check_curve = [](const SootLambdaCurve& c, const std::string& what, const char* x_name, const char* y_names,
                        bool x_positive) {
    if (c.lambda.size() < 2 || c.lambda.size() != c.soot_pct.size())
      throw LpvError(what + ": needs at least 2 knots, as many " + y_names + " as " + x_name + " values");
    for (std::size_t k = 0; k < c.lambda.size(); ++k) {
      if (!std::isfinite(c.lambda[k]) || !std::isfinite(c.soot_pct[k]) || (x_positive && !(c.lambda[k] > 0)))
        throw LpvError(what + ": knot " + std::to_string(k) + " is not finite" + (x_positive ? " or lambda <= 0" : ""));
      if (k > 0 && !(c.lambda[k] > c.lambda[k - 1]))
        throw LpvError(what + ": " + x_name + " not strictly increasing at knot " + std::to_string(k));
    }
  };
  if (soot_lambda) {
    check_curve(*soot_lambda, "LPV soot lambda curve", "lambda", "soot values", true);
    if (!emissions_state().linear())
      throw LpvError("LPV soot lambda curve: needs a linear emissions state (the term adds % soot)");
  }
  if (nox_egr) {
    if (!soot_lambda) throw LpvError("LPV NOx EGR curve: a format 3 term, needs the soot lambda curve too");
    check_curve(*nox_egr, "LPV NOx EGR curve", "EGR-rate deviation", "ratios", false);
  }
  for (int i = 0; i < num_speeds(); ++i)
    for (int j = 0; j < num_fuels(); ++j) {
      const LpvPoint& p = point(i, j);
      auto where = [&](const char* what) {
        std::ostringstream os;
        os << "LPV point (" << i << ", " << j << ") at N_e = " << N_e_rpm_[i] << " rpm, w_inj = " << w_inj_mg_[j]
           << " mg: " << what;
        return LpvError(os.str());
      };
      if (!p.emissions.A.allFinite() || !p.emissions.B.allFinite() || !p.emissions.x_ss.allFinite() ||
          !p.emissions.u_ss.allFinite() || !p.emissions.sigma_x.allFinite() || !p.emissions.sigma_u.allFinite())
        throw where("emissions model has a non-finite entry");
      if ((p.emissions.sigma_x.array() <= 0).any() || (p.emissions.sigma_u.array() <= 0).any())
        throw where("emissions normalisation sigma_x / sigma_u must be positive");
      if (!p.emissions.state.log_offset.allFinite() || (p.emissions.state.log_offset.array() < 0).any())
        throw where("emissions state log offsets must be finite and >= 0");
      if (!(p.emissions.state == emissions_state()))
        throw where("emissions state map differs from point (0, 0)'s (one map per table)");
      if (!p.airpath.A.allFinite() || !p.airpath.B.allFinite() || !p.airpath.B_f.allFinite() ||
          !p.airpath.z_ss.allFinite() || !p.airpath.v_ss.allFinite())
        throw where("airpath model has a non-finite entry");
      // Above twice the EGR fraction: lambda_estimate's root at u_ss is λ_ss only then (the quadratic's other root is
      // λ_ss χ_ss/(λ_ss − χ_ss)).
      if (soot_lambda ? !(std::isfinite(p.emissions.lambda_ss) && p.emissions.lambda_ss > 2 * p.emissions.u_ss[1] / 100 &&
                          p.emissions.lambda_ss > 0)
                      : p.emissions.lambda_ss != 0)
        throw where(soot_lambda ? "emissions lambda_ss must be finite and above twice the EGR fraction (format 3)"
                                : "emissions lambda_ss without the table's soot lambda curve");
    }
}

}  // namespace dieselmpc::hierarchicalmpc
