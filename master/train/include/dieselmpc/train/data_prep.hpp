// The paper's data procedure (Sec. 2.1) before training: correlation table and input selection,
// Mahalanobis outlier removal of transient points against the steady-state set, split, duplication,
// z-score statistics. Pure functions on plain arrays, so each step is testable on hand-made data.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <span>
#include <string>
#include <vector>

#include "dieselmpc/train/rng.hpp"

namespace dieselmpc::train {

// Normalised cross-covariance at zero lag (MATLAB xcov(x, y, 0, 'coeff')):
//   sum((x - mean x)(y - mean y)) / sqrt(sum (x - mean x)^2 * sum (y - mean y)^2),
// i.e. Pearson's r. A constant series has no defined value; it is reported as 0 (it carries no
// information about y), which is how the paper's ~1e-16 entries for pre-injection read.
double normalized_xcov(std::span<const double> x, std::span<const double> y);

struct XcovTable {
  std::vector<std::string> candidates;   // rows
  std::vector<std::string> outputs;      // columns within each dataset
  std::vector<std::string> datasets;     // e.g. {"transient", "steady state"}
  // value[d][c][o]
  std::vector<std::vector<std::vector<double>>> value;
};

// Selection rule: keep a candidate when, in EVERY dataset, its largest |r| over the outputs is at
// least `threshold`. A signal that does not co-vary with the emissions in one of the datasets (as
// pre-injection in the paper's steady-state set, |r| ~ 1e-16) cannot be learnt from that set and is
// dropped. With the paper's Table 1 and threshold 0.05 this keeps exactly the paper's 10 inputs.
struct Selection {
  std::vector<std::string> kept;
  std::vector<std::string> dropped;
  std::vector<double> score;  // per candidate: min over datasets of max over outputs of |r|
};
Selection select_inputs(const XcovTable& table, double threshold);

// Mean and covariance (denominator n - 1) of the rows of X (samples x dims).
struct Gaussian {
  Eigen::VectorXd mean;
  Eigen::MatrixXd cov;
};
Gaussian fit_gaussian(const Eigen::MatrixXd& X);

// Mahalanobis distance r_i = sqrt((x_i - mu)^T Sigma^-1 (x_i - mu)) of every row of X. Throws
// std::runtime_error naming the column when Sigma is singular (a constant or collinear input).
std::vector<double> mahalanobis(const Eigen::MatrixXd& X, const Gaussian& g,
                                const std::vector<std::string>& column_names);

// The chi-square quantile: x with P(chi2_dof <= x) = p. sqrt of it is the default epsilon: for
// Gaussian data, a fraction 1 - p of points lies farther than that from the mean.
double chi_square_quantile(double p, std::size_t dof);

// Split sizes for n items: train = round(n * f_train), val = round(n * f_val), test = the rest.
struct SplitSizes {
  std::size_t train = 0, val = 0, test = 0;
};
SplitSizes split_sizes(std::size_t n, double f_train, double f_val);

struct SplitIndices {
  std::vector<std::size_t> train, val, test;
};
// A seeded random permutation of 0..n-1 cut by split_sizes().
SplitIndices split_indices(std::size_t n, double f_train, double f_val, Rng& rng);

// Block-wise split of a time series (issue 12: a held-out transient test figure). `segment_first[r]` is the
// first row of file row r's segment (a run that starts in steady state; Segments::first); `rows` the rows to
// split (increasing file rows, e.g. those left after the outlier removal). Each segment is cut into
// contiguous blocks of `block_rows` file rows (a last piece shorter than half a block joins the block
// before it), so a block never straddles a segment boundary. The blocks, in a seeded random order, fill the
// test subset until it holds split_sizes()'s test count of `rows`, then the validation subset likewise; the
// rest is training (each share within one block of its target). Then, with `guard_rows` > 0, the training
// rows closer than `guard_rows` file rows to a validation or test row of their segment are left out of all
// three subsets (`guard_dropped`), so that no training reading's neighbours within a lag filter's span are
// held-out rows, and a held-out row is at least that far from every fitted one. Each subset in file order.
struct BlockSplit {
  SplitIndices split;
  std::size_t blocks = 0;         // blocks cut
  std::size_t guard_dropped = 0;  // training rows left out by the guard
};
BlockSplit split_blocks(const std::vector<std::size_t>& rows, const std::vector<std::size_t>& segment_first,
                        std::size_t block_rows, std::size_t guard_rows, double f_train, double f_val, Rng& rng);

// Z-score statistics per row of X (dims x samples); std with denominator n - 1.
// Throws naming the variable when a std is 0 (constant in the training split).
struct ZScore {
  std::vector<double> mean, std;
};
ZScore fit_zscore(const Eigen::MatrixXd& X, const std::vector<std::string>& names, const std::string& what);
Eigen::MatrixXf apply_zscore(const Eigen::MatrixXd& X, const ZScore& z);

}  // namespace dieselmpc::train
