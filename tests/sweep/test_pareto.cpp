// The Pareto front against the definition, computed by brute force on synthetic tables: random clouds,
// ties, duplicates, infeasible points, non-finite objectives.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "dieselmpc/sweep/pareto.hpp"

using namespace dieselmpc::sweep;

namespace {

// Every feasible finite point that no other feasible finite point dominates (the definition, O(n^2)).
std::vector<std::size_t> brute_force(const std::vector<ParetoPoint>& p) {
  auto usable = [&](std::size_t i) { return p[i].feasible && std::isfinite(p[i].x) && std::isfinite(p[i].y); };
  std::vector<std::size_t> out;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (!usable(i)) continue;
    bool dominated = false;
    for (std::size_t j = 0; j < p.size() && !dominated; ++j)
      dominated = usable(j) && p[j].x <= p[i].x && p[j].y <= p[i].y && (p[j].x < p[i].x || p[j].y < p[i].y);
    if (!dominated) out.push_back(i);
  }
  return out;
}

std::vector<std::size_t> sorted(std::vector<std::size_t> v) {
  std::sort(v.begin(), v.end());
  return v;
}

}  // namespace

TEST(SweepPareto, HandMadeTable) {
  // x = NOx, y = soot. (4, 1) (2, 2) (1, 4) are the front; (3, 3) is dominated by (2, 2); (0.5, 0.5) is
  // infeasible (over the torque limit) and must neither join nor remove anything.
  const std::vector<ParetoPoint> p{{3, 3}, {1, 4}, {2, 2}, {4, 1}, {0.5, 0.5, false}, {5, 5}};
  const auto f = pareto_front(p);
  EXPECT_EQ(f, (std::vector<std::size_t>{1, 2, 3}));  // ordered by x
  EXPECT_TRUE(dominates(p[2], p[0]));
  EXPECT_FALSE(dominates(p[0], p[0]));
}

TEST(SweepPareto, TiesAndDuplicates) {
  // Same x: only the lower y; same point twice: both; same y at larger x: dominated.
  const std::vector<ParetoPoint> p{{1, 5}, {1, 3}, {2, 3}, {2, 1}, {2, 1}, {3, 1}, {NAN, 0}, {0, INFINITY}};
  EXPECT_EQ(sorted(pareto_front(p)), sorted(brute_force(p)));
  EXPECT_EQ(sorted(pareto_front(p)), (std::vector<std::size_t>{1, 3, 4}));
}

TEST(SweepPareto, RandomTablesAgreeWithTheDefinition) {
  std::mt19937_64 rng(42);
  for (int trial = 0; trial < 300; ++trial) {
    const std::size_t n = 1 + rng() % 60;
    std::vector<ParetoPoint> p(n);
    for (auto& q : p) {
      // Coarse values so that ties happen often.
      q.x = static_cast<double>(rng() % 12);
      q.y = static_cast<double>(rng() % 12);
      q.feasible = rng() % 4 != 0;
    }
    const auto f = pareto_front(p);
    ASSERT_EQ(sorted(f), brute_force(p)) << "trial " << trial;
    for (std::size_t k = 1; k < f.size(); ++k) ASSERT_LE(p[f[k - 1]].x, p[f[k]].x);
  }
}

TEST(SweepPareto, EmptyAndAllInfeasible) {
  EXPECT_TRUE(pareto_front({}).empty());
  const std::vector<ParetoPoint> p{{1, 1, false}, {2, 0, false}};
  EXPECT_TRUE(pareto_front(p).empty());
}
