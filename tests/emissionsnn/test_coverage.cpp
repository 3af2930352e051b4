// Closed-loop coverage (train/coverage.hpp): the nearest-neighbour distances against a brute-force loop, and
// the coverage criterion on a hand-made case whose answer is known.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>

#include "dieselmpc/test_support/scratch.hpp"
#include "dieselmpc/train/coverage.hpp"

namespace tr = dieselmpc::train;
namespace fs = std::filesystem;

TEST(Coverage, NearestNeighbourDistancesEqualABruteForceLoop) {
  Eigen::MatrixXd R = Eigen::MatrixXd::Random(3, 700), Q = Eigen::MatrixXd::Random(3, 300);
  const std::vector<double> d = tr::nearest_neighbour_distances(R, Q, false);
  const std::vector<double> own = tr::nearest_neighbour_distances(R, R, true);
  for (Eigen::Index j = 0; j < Q.cols(); ++j) {
    double best = std::numeric_limits<double>::infinity();
    for (Eigen::Index i = 0; i < R.cols(); ++i) best = std::min(best, (R.col(i) - Q.col(j)).norm());
    EXPECT_NEAR(d[static_cast<std::size_t>(j)], best, 1e-7) << j;
  }
  for (Eigen::Index j = 0; j < R.cols(); j += 37) {
    double best = std::numeric_limits<double>::infinity();
    for (Eigen::Index i = 0; i < R.cols(); ++i)
      if (i != j) best = std::min(best, (R.col(i) - R.col(j)).norm());
    EXPECT_NEAR(own[static_cast<std::size_t>(j)], best, 1e-7) << j;
  }
}

TEST(Coverage, ALargeReferenceIsSearchedInSmallerBlocksWithTheSameResult) {
  // 40000 reference columns: 2^23 / 40000 = 209 queries per block, so 600 queries span three blocks, the last partial.
  const Eigen::MatrixXd R = Eigen::MatrixXd::Random(2, 40000), Q = Eigen::MatrixXd::Random(2, 600);
  const tr::Neighbours nb = tr::nearest_neighbours(R, Q, 1);
  for (Eigen::Index j = 0; j < Q.cols(); ++j) {
    Eigen::Index at = 0;
    const double best = (R.colwise() - Q.col(j)).colwise().norm().minCoeff(&at);
    EXPECT_EQ(nb.index[static_cast<std::size_t>(j)], at) << j;
    EXPECT_NEAR(nb.distance[static_cast<std::size_t>(j)], best, 1e-7) << j;
  }
}

// Training rows on a 1-D grid 0, 1, ..., 100 (std 1, so z = x); a run with samples at 50.5 (0.5 from a row:
// covered at radius 0.6), 100.5 (covered), 103 (not) and -0.7 (not).
TEST(Coverage, CountsSamplesWithinAFixedRadiusOfATrainingRow) {
  Eigen::MatrixXd R(1, 101);
  for (int i = 0; i <= 100; ++i) R(0, i) = i;
  const dieselmpc::test_support::Scratch scratch("coverage");  // removed also when an ASSERT ends the test
  const fs::path& dir = scratch.path();
  std::ofstream(dir / "run_a.csv") << "time,nn.x\ns,kPa\n0,50.5\n0.1,100.5\n0.2,103\n0.3,-0.7\n";
  const tr::CoverageReport r = tr::closed_loop_coverage({"x"}, R, {0.0}, {1.0}, dir, {"nn.x"}, 0.6);
  EXPECT_DOUBLE_EQ(r.radius, 0.6);
  EXPECT_NEAR(r.training_spacing_p99, 1.0, 1e-12);  // reported for context only
  EXPECT_NEAR(r.sample_distance_quantiles[0], 0.6, 1e-12);  // distances 0.5, 0.5, 0.7, 3: median 0.6
  ASSERT_EQ(r.runs.size(), 1u);
  EXPECT_EQ(r.runs[0].samples, 4u);
  EXPECT_EQ(r.runs[0].covered, 2u);
  EXPECT_EQ(r.runs[0].outside_range[0], 3u);  // 100.5, 103 and -0.7 are outside [0, 100]
  EXPECT_DOUBLE_EQ(r.share(), 0.5);
  EXPECT_NE(tr::coverage_markdown(r, "test").find("Covered: 2 of 4 samples, 50.00 %"), std::string::npos);
  // The criterion does not depend on the data's density: against a grid ten times as dense over the same range
  // (own spacing 0.1, so the old criterion's threshold would fall to 0.1 and cover only 50.5) the same samples
  // are covered.
  Eigen::MatrixXd dense(1, 1001);
  for (int i = 0; i <= 1000; ++i) dense(0, i) = 0.1 * i;
  const tr::CoverageReport rd = tr::closed_loop_coverage({"x"}, dense, {0.0}, {1.0}, dir, {"nn.x"}, 0.6);
  EXPECT_NEAR(rd.training_spacing_p99, 0.1, 1e-9);
  EXPECT_EQ(rd.runs[0].covered, 2u);
  EXPECT_THROW(tr::closed_loop_coverage({"x"}, R, {0.0}, {1.0}, dir, {"nn.x"}, 0.0), std::invalid_argument);
  std::ofstream(dir / "run_b.csv") << "time,nn.y\ns,kPa\n0,1\n";
  try {
    tr::closed_loop_coverage({"x"}, R, {0.0}, {1.0}, dir, {"nn.x"});
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("run_b.csv: no column 'nn.x'"), std::string::npos) << e.what();
  }
}

TEST(Coverage, ANonFiniteRunValueIsAnErrorNamingFileColumnAndRow) {
  Eigen::MatrixXd R(1, 11);
  for (int i = 0; i <= 10; ++i) R(0, i) = i;
  const dieselmpc::test_support::Scratch dir("coverage");
  std::ofstream(dir / "run_a.csv") << "time,nn.x\ns,kPa\n0,1\n0.1,2\n0.2,nan\n0.3,4\n";
  try {
    tr::closed_loop_coverage({"x"}, R, {0.0}, {1.0}, dir.path(), {"nn.x"}, 0.6);
    FAIL() << "a NaN sample counted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("run_a.csv: column 'nn.x', data row 3: value is NaN"), std::string::npos) << e.what();
  }
}
