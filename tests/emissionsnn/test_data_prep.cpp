// Cross-covariance, the selection rule, Mahalanobis removal, chi-square quantiles, split sizes and
// z-scores on hand-made data; the block split's guard against the shipped dataset's analyser filters.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>
#include <vector>

#include "dieselmpc/test_paths.hpp"
#include "dieselmpc/train/analyser_lag.hpp"
#include "dieselmpc/train/data_prep.hpp"
#include "dieselmpc/train/train_pipeline.hpp"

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

namespace {
// Segment table (Segments::first) of consecutive segments of the given lengths.
std::vector<std::size_t> segments_of(const std::vector<std::size_t>& lengths) {
  std::vector<std::size_t> first;
  for (std::size_t len : lengths) {
    const std::size_t start = first.size();
    first.insert(first.end(), len, start);
  }
  return first;
}
std::vector<std::size_t> all_rows(std::size_t n) {
  std::vector<std::size_t> v(n);
  for (std::size_t i = 0; i < n; ++i) v[i] = i;
  return v;
}
// 0 train, 1 val, 2 test, -1 in no subset.
std::vector<int> subset_of_rows(const tr::SplitIndices& s, std::size_t n) {
  std::vector<int> k(n, -1);
  for (int sub = 0; sub < 3; ++sub)
    for (std::size_t r : (sub == 0 ? s.train : sub == 1 ? s.val : s.test)) {
      EXPECT_EQ(k.at(r), -1) << "row " << r << " in two subsets";
      k.at(r) = sub;
    }
  return k;
}
}  // namespace

TEST(BlockSplit, BlocksNeverStraddleASegmentAndKeepTheShares) {
  // The shipped file's layout, shortened: an open-loop program of 1000 rows, then segments of 650 and 1030 rows;
  // blocks of 100 rows. Written out independently: segment 1 has 6 full blocks and a 50-row piece (half a block:
  // a block of its own), segment 2 has 10 blocks, its 30-row piece joining the last (130 rows).
  const std::vector<std::size_t> first = segments_of({1000, 650, 1030});
  std::vector<std::size_t> block(first.size());
  for (std::size_t r = 0; r < first.size(); ++r) {
    if (r < 1000) block[r] = r / 100;
    else if (r < 1650) block[r] = 10 + (r - 1000) / 100;
    else block[r] = 17 + std::min<std::size_t>(9, (r - 1650) / 100);
  }
  tr::Rng rng(1, tr::RngStream::BlockSplit);
  const tr::BlockSplit bs = tr::split_blocks(all_rows(first.size()), first, 100, 0, 0.70, 0.15, rng);
  EXPECT_EQ(bs.blocks, 27u);
  EXPECT_EQ(bs.guard_dropped, 0u);
  const std::vector<int> k = subset_of_rows(bs.split, first.size());
  for (std::size_t r = 0; r < first.size(); ++r) {
    ASSERT_NE(k[r], -1) << "row " << r << " left out without a guard";
    if (r > 0 && block[r] == block[r - 1]) {
      ASSERT_EQ(k[r], k[r - 1]) << "a block split at row " << r;
    }
  }
  // 2680 rows: test 402 and val 402 targets (split_sizes), each reached within one block (<= 130 rows) over.
  const tr::SplitSizes target = tr::split_sizes(first.size(), 0.70, 0.15);
  EXPECT_GE(bs.split.test.size(), target.test);
  EXPECT_LT(bs.split.test.size(), target.test + 130);
  EXPECT_GE(bs.split.val.size(), target.val);
  EXPECT_LT(bs.split.val.size(), target.val + 130);
  EXPECT_NEAR(static_cast<double>(bs.split.train.size()) / first.size(), 0.70, 0.1);
  EXPECT_TRUE(std::is_sorted(bs.split.test.begin(), bs.split.test.end()));
  // Seeded: the same seed gives the same split, another seed another one.
  tr::Rng same(1, tr::RngStream::BlockSplit), other(2, tr::RngStream::BlockSplit);
  EXPECT_EQ(tr::split_blocks(all_rows(first.size()), first, 100, 0, 0.70, 0.15, same).split.test, bs.split.test);
  EXPECT_NE(tr::split_blocks(all_rows(first.size()), first, 100, 0, 0.70, 0.15, other).split.test, bs.split.test);
}

TEST(BlockSplit, SharesAreOfTheGivenRowsAndTheGuardKeepsTrainingRowsAway) {
  // Every third row removed (as by the outlier removal): the shares count the rows given, not the file's.
  const std::vector<std::size_t> first = segments_of({600, 900});
  std::vector<std::size_t> rows;
  for (std::size_t r = 0; r < first.size(); ++r)
    if (r % 3 != 0) rows.push_back(r);
  tr::Rng rng(3, tr::RngStream::BlockSplit);
  const std::size_t guard = 7;
  const tr::BlockSplit bs = tr::split_blocks(rows, first, 50, guard, 0.70, 0.15, rng);
  const tr::SplitSizes target = tr::split_sizes(rows.size(), 0.70, 0.15);
  EXPECT_GE(bs.split.test.size(), target.test);
  EXPECT_LT(bs.split.test.size(), target.test + 34);  // a block holds 33 or 34 of the given rows
  const std::vector<int> k = subset_of_rows(bs.split, first.size());
  std::size_t dropped = 0;
  for (std::size_t r = 0; r < first.size(); ++r) {
    if (r % 3 == 0) {
      EXPECT_EQ(k[r], -1) << "row " << r << " was not given";
      continue;
    }
    // Nearest held-out (val/test) row of the same segment, in file rows.
    std::size_t nearest = first.size();
    for (std::size_t q = 0; q < first.size(); ++q)
      if (first[q] == first[r] && k[q] >= 1) nearest = std::min(nearest, q > r ? q - r : r - q);
    if (k[r] == 0) {
      EXPECT_GE(nearest, guard) << "training row " << r << " next to a held-out row";
    }
    if (k[r] == -1) {
      ++dropped;
      EXPECT_LT(nearest, guard) << "row " << r << " left out though far from every held-out row";
    }
  }
  EXPECT_EQ(dropped, bs.guard_dropped);
  EXPECT_GT(dropped, 0u);
}

// The guard at its boundary, against the analysers' lag windows (the shipped transient file's instruments at its
// 10 Hz, the default --split-guard). A reading of row r is made of the engine values of rows r - past ... r + future
// of its segment (LagFilter), so a training reading and a held-out one share an engine value when their rows are
// closer than the filter's taps. Independently of split_blocks' search: the rows guard - 1, guard and guard + 1 away
// from a held-out stretch (on both sides, nearer to no other held-out row) are left out, kept, kept; and no kept
// training row's window of either filter reaches a held-out row or shares a row with a held-out row's window. The
// NOx filter's 25 taps are what the 25-row guard is for: at guard - 1 the windows would share a row.
TEST(BlockSplit, GuardBoundaryAgainstTheAnalysersLagWindows) {
  const double h = 0.1;  // the transient file's sample period (10 Hz, its first header line)
  const auto guard = static_cast<std::size_t>(std::llround(tr::TrainConfig{}.split_guard_s / h));  // as train does
  ASSERT_EQ(guard, 25u);
  const std::filesystem::path data = std::filesystem::path(DMPC_TEST_RESOURCES_DIR) / "dyno" / "transient.csv";
  std::vector<tr::LagFilter> filters;
  for (const char* output : {"NOx", "soot"}) {
    const auto lag = tr::analyser_lag(data, output);
    ASSERT_TRUE(lag) << output;
    filters.push_back(tr::lag_filter(*lag, h));
  }
  ASSERT_EQ(filters[0].taps.size(), 25u);  // CLD: 21 rows back, 3 ahead
  ASSERT_EQ(filters[0].future, 3);
  ASSERT_EQ(filters[1].taps.size(), 9u);  // opacimeter: 7 back, 1 ahead
  ASSERT_EQ(filters[1].future, 1);
  const std::vector<std::size_t> first = segments_of({4000, 2600});
  const std::size_t n = first.size();
  tr::Rng rng(5, tr::RngStream::BlockSplit);
  const tr::BlockSplit bs = tr::split_blocks(all_rows(n), first, 200, guard, 0.70, 0.15, rng);
  const std::vector<int> k = subset_of_rows(bs.split, n);
  auto held = [&](std::size_t r) { return k[r] >= 1; };
  auto same_segment = [&](long r, std::size_t of) { return r >= 0 && static_cast<std::size_t>(r) < n && first[static_cast<std::size_t>(r)] == first[of]; };
  // The boundary rows, found from the held-out stretches' edges.
  std::size_t checked[3] = {0, 0, 0};
  for (std::size_t a = 0; a < n; ++a) {
    if (!held(a)) continue;
    for (const int side : {-1, +1}) {
      const long next = static_cast<long>(a) + side;
      if (same_segment(next, a) && held(static_cast<std::size_t>(next))) continue;  // not the stretch's edge on this side
      for (std::size_t i = 0; i < 3; ++i) {
        const std::size_t d = guard - 1 + i;
        const long x = static_cast<long>(a) + side * static_cast<long>(d);
        if (!same_segment(x, a)) continue;
        bool nearer = false;  // another held-out row nearer to x than d
        for (long q = x - static_cast<long>(d) + 1; q < x + static_cast<long>(d) && !nearer; ++q)
          nearer = same_segment(q, a) && held(static_cast<std::size_t>(q));
        if (nearer) continue;
        EXPECT_EQ(k[static_cast<std::size_t>(x)], d < guard ? -1 : 0) << "row " << x << ", " << d << " rows from held-out row " << a;
        ++checked[i];
      }
    }
  }
  for (std::size_t i = 0; i < 3; ++i) EXPECT_GE(checked[i], 4u) << "too few stretch edges at distance " << guard - 1 + i;
  // No kept training reading shares an engine value with a held-out reading (nor is one itself).
  for (const tr::LagFilter& f : filters) {
    const long back = f.past(), ahead = f.future;
    for (std::size_t r = 0; r < n; ++r) {
      if (k[r] != 0) continue;
      for (long q = static_cast<long>(r) - back - ahead; q <= static_cast<long>(r) + back + ahead; ++q)
        if (same_segment(q, r) && held(static_cast<std::size_t>(q))) {
          ADD_FAILURE() << "training row " << r << " and held-out row " << q << " share lag-window rows (taps " << f.taps.size() << ")";
          break;
        }
    }
  }
  // ... and the guard is no longer than the NOx filter needs: windows of rows guard - 1 apart share a row.
  EXPECT_EQ(static_cast<long>(guard) - 1, filters[0].past() + filters[0].future);
}

TEST(BlockSplit, BadArgumentsAreRefused) {
  const std::vector<std::size_t> first = segments_of({10, 10});
  tr::Rng rng(1, tr::RngStream::BlockSplit);
  EXPECT_THROW(tr::split_blocks(all_rows(20), first, 0, 0, 0.7, 0.15, rng), std::invalid_argument);
  EXPECT_THROW(tr::split_blocks({3, 2}, first, 5, 0, 0.7, 0.15, rng), std::invalid_argument);
  EXPECT_THROW(tr::split_blocks({25}, first, 5, 0, 0.7, 0.15, rng), std::invalid_argument);
  std::vector<std::size_t> broken = first;
  broken[15] = 3;  // not a segment start
  EXPECT_THROW(tr::split_blocks(all_rows(20), broken, 5, 0, 0.7, 0.15, rng), std::invalid_argument);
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
