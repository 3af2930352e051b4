#include "dieselmpc/train/gemm.hpp"

#include <Eigen/Core>
#include <algorithm>
#include <atomic>

namespace dieselmpc::train {

#include "gemm_product.inc"

const char* to_string(GemmIsa isa) {
  return isa == GemmIsa::Avx512 ? "avx512" : isa == GemmIsa::Avx2Fma ? "avx2+fma" : "generic (SSE2)";
}

namespace {
std::atomic<int> isa_limit{static_cast<int>(GemmIsa::Avx512)};  // limit_gemm_isa
}

void limit_gemm_isa(GemmIsa max) { isa_limit.store(static_cast<int>(max)); }

GemmIsa gemm_isa_for_this_cpu() {
  // Immutable after the first call; the trainer is not FMU code.
  static const GemmIsa isa = [] {
    if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
        __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("fma"))
      return GemmIsa::Avx512;
    if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) return GemmIsa::Avx2Fma;
    return GemmIsa::Generic;
  }();
  return static_cast<GemmIsa>(std::min(static_cast<int>(isa), isa_limit.load()));
}

void gemm(bool ta, bool tb, long m, long n, long k, const float* A, long lda, const float* B, long ldb, float* C,
          long ldc, GemmIsa isa) {
  if (isa == GemmIsa::Avx512) return kernels::gemm_avx512(ta, tb, m, n, k, A, lda, B, ldb, C, ldc);
  if (isa == GemmIsa::Avx2Fma) return kernels::gemm_avx2_fma(ta, tb, m, n, k, A, lda, B, ldb, C, ldc);
  kernels::gemm_generic(ta, tb, m, n, k, A, lda, B, ldb, C, ldc);
}

void kernels::gemm_generic(bool ta, bool tb, long m, long n, long k, const float* A, long lda, const float* B,
                           long ldb, float* C, long ldc) {
  product(ta, tb, m, n, k, A, lda, B, ldb, C, ldc);
}

}  // namespace dieselmpc::train
