// The trainer's single-precision matrix products, run-time dispatched: an AVX-512 or AVX2+FMA build of
// Eigen's GEMM where the CPU has it (2-3x faster than the SSE2 baseline on the paper-size network), Eigen's
// baseline x86-64 build otherwise, so every binary linking the trainer (the `dieselmpc` CLI) runs on any x86-64.
// Column-major, leading dimensions in elements; C (m x n) is overwritten: C = op(A) * op(B), op(X) = X or X^T.
#pragma once

namespace dieselmpc::train {

enum class GemmIsa { Generic, Avx2Fma, Avx512 };
const char* to_string(GemmIsa isa);

// The best kernel for this CPU (__builtin_cpu_supports: AVX-512 F/VL/DQ/BW, else AVX2 + FMA; it checks the
// OS's register state too).
GemmIsa gemm_isa_for_this_cpu();  // the best this CPU runs, at most the limit below
// Caps what gemm_isa_for_this_cpu() answers from now on (bench_emissionsnn_train_portable: the baseline kernel).
void limit_gemm_isa(GemmIsa max);

void gemm(bool trans_a, bool trans_b, long m, long n, long k, const float* A, long lda, const float* B, long ldb,
          float* C, long ldc, GemmIsa isa = gemm_isa_for_this_cpu());

namespace kernels {
// The builds (gemm.cpp, gemm_avx2_fma.cpp, gemm_avx512.cpp); use gemm() above.
void gemm_generic(bool ta, bool tb, long m, long n, long k, const float* A, long lda, const float* B, long ldb,
                  float* C, long ldc);
void gemm_avx2_fma(bool ta, bool tb, long m, long n, long k, const float* A, long lda, const float* B, long ldb,
                   float* C, long ldc);
void gemm_avx512(bool ta, bool tb, long m, long n, long k, const float* A, long lda, const float* B, long ldb,
                 float* C, long ldc);
}  // namespace kernels

}  // namespace dieselmpc::train
