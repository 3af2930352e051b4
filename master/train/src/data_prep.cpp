#include "dieselmpc/train/data_prep.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>

namespace dieselmpc::train {

double normalized_xcov(std::span<const double> x, std::span<const double> y) {
  if (x.size() != y.size()) throw std::invalid_argument("normalized_xcov: series of different lengths");
  const std::size_t n = x.size();
  if (n < 2) return 0.0;
  const double mx = std::accumulate(x.begin(), x.end(), 0.0) / static_cast<double>(n);
  const double my = std::accumulate(y.begin(), y.end(), 0.0) / static_cast<double>(n);
  double sxy = 0.0, sxx = 0.0, syy = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double dx = x[i] - mx, dy = y[i] - my;
    sxy += dx * dy;
    sxx += dx * dx;
    syy += dy * dy;
  }
  // "Constant" relative to the data's magnitude: rounding of the mean leaves ~1e-32 * mean^2 * n.
  const double tiny_x = 1e-24 * (mx * mx + 1e-300) * static_cast<double>(n);
  const double tiny_y = 1e-24 * (my * my + 1e-300) * static_cast<double>(n);
  if (sxx <= tiny_x || syy <= tiny_y) return 0.0;
  return std::clamp(sxy / std::sqrt(sxx * syy), -1.0, 1.0);
}

Selection select_inputs(const XcovTable& t, double threshold) {
  Selection s;
  for (std::size_t c = 0; c < t.candidates.size(); ++c) {
    double worst = std::numeric_limits<double>::infinity();
    for (std::size_t d = 0; d < t.value.size(); ++d) {
      double best = 0.0;
      for (double r : t.value[d][c]) best = std::max(best, std::abs(r));
      worst = std::min(worst, best);
    }
    if (t.value.empty()) worst = 0.0;
    s.score.push_back(worst);
    (worst >= threshold ? s.kept : s.dropped).push_back(t.candidates[c]);
  }
  return s;
}

Gaussian fit_gaussian(const Eigen::MatrixXd& X) {
  if (X.rows() < 2) throw std::runtime_error("fit_gaussian: need at least 2 samples");
  Gaussian g;
  g.mean = X.colwise().mean().transpose();
  const Eigen::MatrixXd C = X.rowwise() - g.mean.transpose();
  g.cov = (C.transpose() * C) / static_cast<double>(X.rows() - 1);
  return g;
}

std::vector<double> mahalanobis(const Eigen::MatrixXd& X, const Gaussian& g, const std::vector<std::string>& names) {
  const Eigen::Index d = g.mean.size();
  if (X.cols() != d) throw std::invalid_argument("mahalanobis: dimension mismatch");
  // Work on the correlation matrix so that the singularity test does not depend on units.
  Eigen::VectorXd sd = g.cov.diagonal().cwiseSqrt();
  for (Eigen::Index i = 0; i < d; ++i)
    if (!(sd(i) > 0.0))
      throw std::runtime_error("Mahalanobis outlier removal: steady-state input '" +
                               (i < static_cast<Eigen::Index>(names.size()) ? names[i] : std::to_string(i)) +
                               "' is constant, its covariance is singular (drop the input or give --epsilon 0 to skip)");
  const Eigen::MatrixXd R = sd.asDiagonal().inverse() * g.cov * sd.asDiagonal().inverse();
  Eigen::LDLT<Eigen::MatrixXd> ldlt(R);
  const Eigen::VectorXd D = ldlt.vectorD();
  if (ldlt.info() != Eigen::Success || D.minCoeff() <= 1e-12 * std::max(1.0, D.maxCoeff())) {
    std::string list;
    for (const auto& n : names) list += (list.empty() ? "" : ", ") + n;
    throw std::runtime_error(
        "Mahalanobis outlier removal: the steady-state correlation matrix of the inputs (" + list +
        ") is singular (smallest pivot " + std::to_string(D.minCoeff()) +
        "): some inputs are linear combinations of others; drop one or give --epsilon 0 to skip the removal");
  }
  std::vector<double> r(static_cast<std::size_t>(X.rows()));
  for (Eigen::Index i = 0; i < X.rows(); ++i) {
    const Eigen::VectorXd z = (X.row(i).transpose() - g.mean).cwiseQuotient(sd);
    r[static_cast<std::size_t>(i)] = std::sqrt(std::max(0.0, z.dot(ldlt.solve(z))));
  }
  return r;
}

namespace {
// Regularised lower incomplete gamma P(a, x) by its power series
//   P(a, x) = x^a e^-x / Gamma(a + 1) * sum_{n>=0} x^n / ((a+1)(a+2)...(a+n)),
// which converges for every x >= 0 (slowly for x >> a, fine for quantiles up to p = 1 - 1e-12).
double gamma_p(double a, double x) {
  if (x <= 0.0) return 0.0;
  double term = 1.0, sum = 1.0;
  for (int n = 1; n < 100000; ++n) {
    term *= x / (a + n);
    sum += term;
    if (term < sum * 1e-17) break;
  }
  return std::exp(a * std::log(x) - x - std::lgamma(a + 1.0)) * sum;
}
}  // namespace

double chi_square_quantile(double p, std::size_t dof) {
  if (!(p > 0.0 && p < 1.0) || dof == 0) throw std::invalid_argument("chi_square_quantile: need 0 < p < 1, dof > 0");
  const double a = 0.5 * static_cast<double>(dof);
  double lo = 0.0, hi = std::max(1.0, 2.0 * static_cast<double>(dof));
  while (gamma_p(a, 0.5 * hi) < p) hi *= 2.0;
  for (int it = 0; it < 200 && hi - lo > 1e-13 * hi; ++it) {
    const double mid = 0.5 * (lo + hi);
    (gamma_p(a, 0.5 * mid) < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

SplitSizes split_sizes(std::size_t n, double f_train, double f_val) {
  if (!(f_train >= 0 && f_val >= 0 && f_train + f_val <= 1.0 + 1e-12))
    throw std::invalid_argument("split fractions must be >= 0 and sum to at most 1");
  SplitSizes s;
  s.train = static_cast<std::size_t>(std::llround(static_cast<double>(n) * f_train));
  s.val = static_cast<std::size_t>(std::llround(static_cast<double>(n) * f_val));
  s.train = std::min(s.train, n);
  s.val = std::min(s.val, n - s.train);
  s.test = n - s.train - s.val;
  return s;
}

SplitIndices split_indices(std::size_t n, double f_train, double f_val, Rng& rng) {
  const SplitSizes s = split_sizes(n, f_train, f_val);
  const std::vector<std::size_t> p = rng.permutation(n);
  SplitIndices out;
  out.train.assign(p.begin(), p.begin() + static_cast<std::ptrdiff_t>(s.train));
  out.val.assign(p.begin() + static_cast<std::ptrdiff_t>(s.train),
                 p.begin() + static_cast<std::ptrdiff_t>(s.train + s.val));
  out.test.assign(p.begin() + static_cast<std::ptrdiff_t>(s.train + s.val), p.end());
  return out;
}

BlockSplit split_blocks(const std::vector<std::size_t>& rows, const std::vector<std::size_t>& segment_first,
                        std::size_t block_rows, std::size_t guard_rows, double f_train, double f_val, Rng& rng) {
  if (block_rows == 0) throw std::invalid_argument("split_blocks: block_rows must be at least 1");
  const std::size_t n_file = segment_first.size();
  for (std::size_t i = 0; i < rows.size(); ++i)
    if (rows[i] >= n_file || (i > 0 && rows[i] <= rows[i - 1]))
      throw std::invalid_argument("split_blocks: rows must be increasing file rows below the segment table's size");
  for (std::size_t r = 0; r < n_file; ++r)
    if (segment_first[r] > r || (r > 0 && segment_first[r] != segment_first[r - 1] && segment_first[r] != r))
      throw std::invalid_argument("split_blocks: segment_first is not a table of contiguous segments");
  // Block of each file row: cut every segment at multiples of block_rows from its first row.
  std::vector<std::size_t> block_of(n_file);
  std::size_t blocks = 0;
  for (std::size_t start = 0; start < n_file;) {
    std::size_t end = start;
    while (end < n_file && segment_first[end] == start) ++end;  // [start, end) is one segment
    const std::size_t len = end - start;
    std::size_t nb = std::max<std::size_t>(1, len / block_rows);
    if (len > nb * block_rows && 2 * (len - nb * block_rows) >= block_rows) ++nb;  // a long enough last piece
    for (std::size_t r = start; r < end; ++r) block_of[r] = blocks + std::min(nb - 1, (r - start) / block_rows);
    blocks += nb;
    start = end;
  }
  std::vector<std::size_t> members(blocks, 0);
  for (std::size_t r : rows) ++members[block_of[r]];
  const SplitSizes target = split_sizes(rows.size(), f_train, f_val);
  // 0 train, 1 val, 2 test
  std::vector<int> subset(blocks, 0);
  std::size_t n_test = 0, n_val = 0;
  for (std::size_t b : rng.permutation(blocks)) {
    if (members[b] == 0) continue;
    if (n_test < target.test) {
      subset[b] = 2;
      n_test += members[b];
    } else if (n_val < target.val) {
      subset[b] = 1;
      n_val += members[b];
    }
  }
  BlockSplit out;
  out.blocks = blocks;
  // Whether a held-out row of r's segment lies closer than guard_rows file rows. A row exactly guard_rows away is kept:
  // readings whose rows are as far apart as a lag filter has taps share no engine value (docs/emissionsnn.md).
  std::vector<bool> held(n_file, false);
  for (std::size_t r : rows) held[r] = subset[block_of[r]] != 0;
  auto near_held = [&](std::size_t r) {
    if (guard_rows == 0) return false;
    const std::size_t lo = segment_first[r];
    for (std::size_t k = 1; k < guard_rows; ++k) {
      if (r >= lo + k && held[r - k]) return true;
      if (r + k < n_file && segment_first[r + k] == lo && held[r + k]) return true;
    }
    return false;
  };
  for (std::size_t r : rows) {
    const int s = subset[block_of[r]];
    if (s == 2) out.split.test.push_back(r);
    else if (s == 1) out.split.val.push_back(r);
    else if (near_held(r)) ++out.guard_dropped;
    else out.split.train.push_back(r);
  }
  return out;
}

ZScore fit_zscore(const Eigen::MatrixXd& X, const std::vector<std::string>& names, const std::string& what) {
  if (X.cols() < 2) throw std::runtime_error("z-score: the training split has fewer than 2 samples");
  ZScore z;
  for (Eigen::Index r = 0; r < X.rows(); ++r) {
    const double m = X.row(r).mean();
    const double var = (X.row(r).array() - m).square().sum() / static_cast<double>(X.cols() - 1);
    const double s = std::sqrt(var);
    if (!(s > 1e-12 * std::max(1.0, std::abs(m))))
      throw std::runtime_error("z-score: " + what + " '" + (r < static_cast<Eigen::Index>(names.size()) ? names[r] : "?") +
                               "' is constant in the training split (std 0); it cannot be normalised");
    z.mean.push_back(m);
    z.std.push_back(s);
  }
  return z;
}

Eigen::MatrixXf apply_zscore(const Eigen::MatrixXd& X, const ZScore& z) {
  Eigen::MatrixXf out(X.rows(), X.cols());
  for (Eigen::Index r = 0; r < X.rows(); ++r)
    out.row(r) = ((X.row(r).array() - z.mean[r]) / z.std[r]).cast<float>();
  return out;
}

}  // namespace dieselmpc::train
