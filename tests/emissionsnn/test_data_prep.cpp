// Cross-covariance, the selection rule, Mahalanobis removal, chi-square quantiles, split sizes and
// z-scores on hand-made data.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <vector>

#include "dieselmpc/train/data_prep.hpp"

namespace tr = dieselmpc::train;

TEST(Xcov, HandComputedSeries) {
  const std::vector<double> x = {1, 2, 3, 4};
  EXPECT_NEAR(tr::normalized_xcov(x, std::vector<double>{2, 4, 6, 8}), 1.0, 1e-15);
  EXPECT_NEAR(tr::normalized_xcov(x, std::vector<double>{4, 3, 2, 1}), -1.0, 1e-15);
  // x = 1,2,3 and y = 1,3,2: deviations (-1,0,1) and (-1,1,0): 1 / sqrt(2 * 2) = 0.5.
  EXPECT_NEAR(tr::normalized_xcov(std::vector<double>{1, 2, 3}, std::vector<double>{1, 3, 2}), 0.5, 1e-15);
  // Invariant to affine changes of units (kPa vs Pa, offset).
  EXPECT_NEAR(tr::normalized_xcov(std::vector<double>{1000, 2000, 3000}, std::vector<double>{11, 13, 12}), 0.5, 1e-15);
  // x = 0,1,0,1 and y = 0,0,1,1: uncorrelated.
  EXPECT_NEAR(tr::normalized_xcov(std::vector<double>{0, 1, 0, 1}, std::vector<double>{0, 0, 1, 1}), 0.0, 1e-15);
}

TEST(Xcov, ConstantSeriesIsZero) {
  // As pre-injection in the paper's steady-state set; also with a large offset (no 1e-17 noise).
  EXPECT_EQ(tr::normalized_xcov(std::vector<double>(5, 1.3), std::vector<double>{1, 2, 3, 5, 4}), 0.0);
  EXPECT_EQ(tr::normalized_xcov(std::vector<double>(7, 1e6 + 0.1), std::vector<double>{1, 2, 3, 5, 4, 0, 1}), 0.0);
  EXPECT_THROW(tr::normalized_xcov(std::vector<double>{1, 2}, std::vector<double>{1}), std::invalid_argument);
}

TEST(Selection, PaperTable1KeepsTheTenInputsAndDropsPreInjection) {
  tr::XcovTable t;
  t.candidates = {"p_rail", "soi_main", "q_main", "q_pilot", "M_e", "N_e", "p_im", "p_em", "maf", "u_egr", "u_vgt"};
  t.outputs = {"NOx", "soot"};
  t.datasets = {"transient", "steady state"};
  // The paper's Table 1, transient then steady state.
  t.value = {{{0.45, -0.32}, {0.27, -0.39}, {0.68, -0.12}, {0.22, 0.07}, {0.67, -0.10}, {0.28, -0.40},
              {0.47, -0.21}, {0.49, -0.22}, {0.39, -0.27}, {-0.23, -0.33}, {-0.32, 0.42}},
             {{-0.09, -0.18}, {-0.03, -0.19}, {0.38, -3.0e-3}, {-8.2e-17, -1.7e-16}, {0.38, -0.02}, {-0.25, -0.07},
              {0.15, 0.15}, {0.11, -0.04}, {0.04, -0.12}, {0.10, 0.22}, {0.08, 0.13}}};
  const tr::Selection s = tr::select_inputs(t, 0.05);
  EXPECT_EQ(s.dropped, std::vector<std::string>{"q_pilot"});
  EXPECT_EQ(s.kept.size(), 10u);
  EXPECT_EQ(s.kept.front(), "p_rail");
  EXPECT_NEAR(s.score[0], 0.18, 1e-12);  // min(max(.45,.32), max(.09,.18))
  EXPECT_NEAR(s.score[3], 1.7e-16, 1e-20);
  // A stricter threshold also drops p_em (score 0.11) and maf (0.12).
  const tr::Selection strict = tr::select_inputs(t, 0.125);
  EXPECT_EQ(strict.dropped, (std::vector<std::string>{"q_pilot", "p_em", "maf"}));
}

TEST(Mahalanobis, HandComputedDistances) {
  // Steady-state points (1,0), (-1,0), (0,2), (0,-2): mean 0, covariance (n-1 = 3) diag(2/3, 8/3).
  Eigen::MatrixXd ss(4, 2);
  ss << 1, 0, -1, 0, 0, 2, 0, -2;
  const tr::Gaussian g = tr::fit_gaussian(ss);
  EXPECT_NEAR(g.mean.norm(), 0.0, 1e-15);
  EXPECT_NEAR(g.cov(0, 0), 2.0 / 3, 1e-15);
  EXPECT_NEAR(g.cov(1, 1), 8.0 / 3, 1e-15);
  EXPECT_NEAR(g.cov(0, 1), 0.0, 1e-15);
  Eigen::MatrixXd ts(3, 2);
  ts << 1, 1, 0, 0, 3, -4;
  const auto r = tr::mahalanobis(ts, g, {"a", "b"});
  EXPECT_NEAR(r[0], std::sqrt(1.5 + 0.375), 1e-12);     // 1/(2/3) + 1/(8/3)
  EXPECT_NEAR(r[1], 0.0, 1e-12);
  EXPECT_NEAR(r[2], std::sqrt(9 * 1.5 + 16 * 0.375), 1e-12);
}

TEST(Mahalanobis, CorrelatedCovarianceMatchesTheInverse) {
  // Sigma = [[2, 1], [1, 2]] -> Sigma^-1 = [[2, -1], [-1, 2]] / 3; for d = (1, 1): d' S^-1 d = 2/3.
  tr::Gaussian g{Eigen::Vector2d(10, 20), (Eigen::Matrix2d() << 2, 1, 1, 2).finished()};
  Eigen::MatrixXd p(2, 2);
  p << 11, 21, 11, 19;  // d = (1, 1) and (1, -1): 2/3 and (2 + 2 + 2)/3 = 2
  const auto r = tr::mahalanobis(p, g, {"a", "b"});
  EXPECT_NEAR(r[0], std::sqrt(2.0 / 3), 1e-12);
  EXPECT_NEAR(r[1], std::sqrt(2.0), 1e-12);
}

TEST(Mahalanobis, SingularCovarianceNamesTheProblem) {
  Eigen::MatrixXd ss(4, 3);
  ss << 1, 2, 5, 2, 4, 5, 3, 6.5, 5, 4, 8, 5;  // third input constant
  const tr::Gaussian g = tr::fit_gaussian(ss);
  try {
    tr::mahalanobis(ss, g, {"p_im", "p_em", "q_pilot"});
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("'q_pilot' is constant"), std::string::npos) << e.what();
  }
  Eigen::MatrixXd col(4, 2);
  col << 1, 2, 2, 4, 3, 6, 4, 8;  // b = 2 a exactly
  try {
    tr::mahalanobis(col, tr::fit_gaussian(col), {"a", "b"});
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("singular"), std::string::npos) << e.what();
  }
}

TEST(ChiSquare, QuantilesAgainstClosedFormAndTables) {
  // dof 2: P(X <= x) = 1 - exp(-x/2) -> x = -2 ln(1 - p).
  EXPECT_NEAR(tr::chi_square_quantile(0.999, 2), -2 * std::log(0.001), 1e-9);
  EXPECT_NEAR(tr::chi_square_quantile(0.5, 2), 2 * std::log(2.0), 1e-9);
  // Standard table values.
  EXPECT_NEAR(tr::chi_square_quantile(0.95, 1), 3.841459, 1e-5);
  EXPECT_NEAR(tr::chi_square_quantile(0.999, 10), 29.58830, 1e-4);
  EXPECT_NEAR(tr::chi_square_quantile(0.99, 5), 15.08627, 1e-4);
}

TEST(Split, SizesOfThePapersDatasets) {
  const auto ss = tr::split_sizes(306, 0.70, 0.15);  // 214.2 -> 214, 45.9 -> 46, rest 46
  EXPECT_EQ(ss.train, 214u);
  EXPECT_EQ(ss.val, 46u);
  EXPECT_EQ(ss.test, 46u);
  const auto ts = tr::split_sizes(12001, 0.70, 0.15);  // 8400.7 -> 8401, 1800.15 -> 1800, rest 1800
  EXPECT_EQ(ts.train, 8401u);
  EXPECT_EQ(ts.val, 1800u);
  EXPECT_EQ(ts.test, 1800u);
  const auto tiny = tr::split_sizes(3, 0.70, 0.15);
  EXPECT_EQ(tiny.train + tiny.val + tiny.test, 3u);
  EXPECT_THROW(tr::split_sizes(10, 0.8, 0.3), std::invalid_argument);
}

TEST(Split, IndicesAreADisjointCoverAndSeeded) {
  tr::Rng a(5, tr::RngStream::Split), b(5, tr::RngStream::Split), c(6, tr::RngStream::Split);
  const auto s = tr::split_indices(100, 0.7, 0.15, a);
  EXPECT_EQ(s.train.size(), 70u);
  EXPECT_EQ(s.val.size(), 15u);
  EXPECT_EQ(s.test.size(), 15u);
  std::set<std::size_t> all(s.train.begin(), s.train.end());
  all.insert(s.val.begin(), s.val.end());
  all.insert(s.test.begin(), s.test.end());
  EXPECT_EQ(all.size(), 100u);
  EXPECT_EQ(*all.rbegin(), 99u);
  EXPECT_EQ(tr::split_indices(100, 0.7, 0.15, b).train, s.train);
  EXPECT_NE(tr::split_indices(100, 0.7, 0.15, c).train, s.train);
  EXPECT_FALSE(std::is_sorted(s.train.begin(), s.train.end()));  // shuffled, not the first 70
}

TEST(ZScore, StatisticsAndConstantColumn) {
  Eigen::MatrixXd X(2, 4);
  X << 1, 2, 3, 4, 10, 10, 10, 10;
  try {
    tr::fit_zscore(X, {"a", "q_pilot"}, "input");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("input 'q_pilot' is constant"), std::string::npos) << e.what();
  }
  X.row(1) << 0, 0, 0, 4;
  const auto z = tr::fit_zscore(X, {"a", "b"}, "input");
  EXPECT_DOUBLE_EQ(z.mean[0], 2.5);
  EXPECT_NEAR(z.std[0], std::sqrt(5.0 / 3), 1e-15);  // sample std of 1..4
  EXPECT_DOUBLE_EQ(z.mean[1], 1.0);
  EXPECT_NEAR(z.std[1], 2.0, 1e-15);                 // sqrt((1+1+1+9)/3)
  const Eigen::MatrixXf n = tr::apply_zscore(X, z);
  EXPECT_NEAR(n(1, 3), 1.5f, 1e-6f);
  EXPECT_NEAR(n(0, 0), -1.5 / std::sqrt(5.0 / 3), 1e-6);
}
