#include "train/gemm.hpp"

#include <Eigen/Core>

namespace dieselmpc::train {

#include "train/gemm_product.inc"

const char* to_string(GemmIsa isa) {
  return isa == GemmIsa::Avx512 ? "avx512" : isa == GemmIsa::Avx2Fma ? "avx2+fma" : "generic (SSE2)";
}

// DIESELMPC_GEMM_GENERIC_ONLY: a build without the AVX2 file (bench_emissionsnn_train_portable measures the
// baseline kernel with it).
GemmIsa gemm_isa_for_this_cpu() {
#ifdef DIESELMPC_GEMM_GENERIC_ONLY
  return GemmIsa::Generic;
#else
  // Immutable after the first call; the trainer is not FMU code.
  static const GemmIsa isa = [] {
    if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
        __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("fma"))
      return GemmIsa::Avx512;
    if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) return GemmIsa::Avx2Fma;
    return GemmIsa::Generic;
  }();
  return isa;
#endif
}

void gemm(bool ta, bool tb, long m, long n, long k, const float* A, long lda, const float* B, long ldb, float* C,
          long ldc, GemmIsa isa) {
#ifndef DIESELMPC_GEMM_GENERIC_ONLY
  if (isa == GemmIsa::Avx512) return kernels::gemm_avx512(ta, tb, m, n, k, A, lda, B, ldb, C, ldc);
  if (isa == GemmIsa::Avx2Fma) return kernels::gemm_avx2_fma(ta, tb, m, n, k, A, lda, B, ldb, C, ldc);
#endif
  (void)isa;
  kernels::gemm_generic(ta, tb, m, n, k, A, lda, B, ldb, C, ldc);
}

void kernels::gemm_generic(bool ta, bool tb, long m, long n, long k, const float* A, long lda, const float* B,
                           long ldb, float* C, long ldc) {
  product(ta, tb, m, n, k, A, lda, B, ldb, C, ldc);
}

}  // namespace dieselmpc::train
