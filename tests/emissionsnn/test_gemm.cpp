// The trainer's dispatched GEMM: both builds against a double-precision triple loop, for every transpose
// combination and leading dimensions larger than the rows (sub-blocks of a bigger array).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "dieselmpc/train/gemm.hpp"
#include "dieselmpc/train/rng.hpp"

namespace tr = dieselmpc::train;

namespace {
double ref(bool ta, bool tb, long i, long j, long k, const std::vector<float>& A, long lda, const std::vector<float>& B,
           long ldb) {
  double s = 0;
  for (long p = 0; p < k; ++p) {
    const double a = ta ? A[static_cast<std::size_t>(p + i * lda)] : A[static_cast<std::size_t>(i + p * lda)];
    const double b = tb ? B[static_cast<std::size_t>(j + p * ldb)] : B[static_cast<std::size_t>(p + j * ldb)];
    s += a * b;
  }
  return s;
}
}  // namespace

TEST(Gemm, BothKernelsEqualADoubleReferenceForEveryTransposeAndStride) {
  tr::Rng rng(7, tr::RngStream::Init);
  const long m = 37, n = 41, k = 129;  // not multiples of any SIMD width
  std::vector<tr::GemmIsa> isas{tr::GemmIsa::Generic};
  if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) isas.push_back(tr::GemmIsa::Avx2Fma);
  if (tr::gemm_isa_for_this_cpu() == tr::GemmIsa::Avx512) isas.push_back(tr::GemmIsa::Avx512);
  for (bool ta : {false, true})
    for (bool tb : {false, true}) {
      const long lda = (ta ? k : m) + 3, ldb = (tb ? n : k) + 5, ldc = m + 2;
      std::vector<float> A(static_cast<std::size_t>(lda * (ta ? m : k))), B(static_cast<std::size_t>(ldb * (tb ? k : n)));
      for (auto& v : A) v = rng.uniform_float(-1.0f, 1.0f);
      for (auto& v : B) v = rng.uniform_float(-1.0f, 1.0f);
      for (tr::GemmIsa isa : isas) {
        std::vector<float> C(static_cast<std::size_t>(ldc * n), 1e30f);  // overwritten, padding untouched
        tr::gemm(ta, tb, m, n, k, A.data(), lda, B.data(), ldb, C.data(), ldc, isa);
        double worst = 0;
        for (long j = 0; j < n; ++j) {
          for (long i = 0; i < m; ++i)
            worst = std::max(worst, std::fabs(C[static_cast<std::size_t>(i + j * ldc)] - ref(ta, tb, i, j, k, A, lda, B, ldb)));
          for (long i = m; i < ldc; ++i) EXPECT_EQ(C[static_cast<std::size_t>(i + j * ldc)], 1e30f);
        }
        // float32 sums of 129 products of magnitude <= 1: a few 1e-6.
        EXPECT_LT(worst, 2e-5) << tr::to_string(isa) << " ta=" << ta << " tb=" << tb;
      }
    }
}
