// The trainer's RNG against the published reference outputs, and the properties the trainer needs.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "dieselmpc/train/rng.hpp"

using dieselmpc::train::Rng;
using dieselmpc::train::RngStream;

TEST(Rng, SplitMix64ReferenceValues) {
  // Outputs of Vigna's splitmix64.c for seed 0 (also the values Java's SplittableRandom(0) yields).
  std::uint64_t x = 0;
  EXPECT_EQ(Rng::splitmix64(x), 0xE220A8397B1DCDAFull);
  EXPECT_EQ(Rng::splitmix64(x), 0x6E789E6AA1B965F4ull);
  EXPECT_EQ(Rng::splitmix64(x), 0x06C45D188009454Full);
}

TEST(Rng, Xoshiro256StarStarReferenceValues) {
  // Reference implementation xoshiro256starstar.c from state {1, 2, 3, 4}.
  Rng r = Rng::from_state(1, 2, 3, 4);
  EXPECT_EQ(r.next_u64(), 11520ull);
  EXPECT_EQ(r.next_u64(), 0ull);
  EXPECT_EQ(r.next_u64(), 1509978240ull);
  EXPECT_EQ(r.next_u64(), 1215971899390074240ull);
}

TEST(Rng, SeedsAndStreamsAreReproducibleAndDistinct) {
  Rng a(42, RngStream::Init), b(42, RngStream::Init), c(42, RngStream::Shuffle), d(43, RngStream::Init);
  const auto va = a.next_u64();
  EXPECT_EQ(va, b.next_u64());
  EXPECT_NE(va, c.next_u64());
  EXPECT_NE(va, d.next_u64());
}

TEST(Rng, UniformFloatRangeAndMoments) {
  Rng r(7);
  double sum = 0, sum2 = 0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    const float v = r.uniform_float(-0.25f, 0.25f);
    ASSERT_GE(v, -0.25f);
    ASSERT_LT(v, 0.25f);
    sum += v;
    sum2 += double(v) * v;
  }
  // U(-a, a): mean 0, variance a^2 / 3 = 0.0208333; standard errors ~3.2e-4 and ~4.7e-5.
  EXPECT_NEAR(sum / n, 0.0, 2e-3);
  EXPECT_NEAR(sum2 / n, 0.0625 / 3, 3e-4);
}

TEST(Rng, BelowIsUnbiased) {
  Rng r(9);
  std::vector<int> count(6, 0);
  const int n = 60000;
  for (int i = 0; i < n; ++i) ++count[r.below(6)];
  double chi2 = 0;
  for (int c : count) chi2 += (c - 10000.0) * (c - 10000.0) / 10000.0;
  EXPECT_LT(chi2, 20.5);  // chi-square, 5 dof: P(> 20.5) ~ 0.001
}

TEST(Rng, ShuffleIsAPermutation) {
  Rng r(3);
  auto p = r.permutation(1000);
  auto s = p;
  std::sort(s.begin(), s.end());
  for (std::size_t i = 0; i < s.size(); ++i) ASSERT_EQ(s[i], i);
  std::size_t fixed = 0;
  for (std::size_t i = 0; i < p.size(); ++i) fixed += (p[i] == i);
  EXPECT_LT(fixed, 10u);  // a random permutation has ~1 fixed point
}
