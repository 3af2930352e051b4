// Dense layer kernels y = act(W x + b), W row-major [rows][cols], in two variants chosen at run time:
// portable x86-64 (SSE2 baseline) and AVX2+FMA. Plain functions on raw float arrays, deliberately
// without Eigen or any other inline template code: a template instantiated under
// __attribute__((target("avx2,fma"))) and again without it would be one symbol to the linker, which
// keeps either copy, so AVX2 code could leak onto the generic path (or the reverse).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string_view>

namespace dieselmpc::nn {

enum class KernelIsa { Auto, Generic, Avx2Fma };
std::string_view to_string(KernelIsa isa);

// True when this CPU (and OS) can run the AVX2+FMA kernel.
bool cpu_has_avx2_fma();
// Auto -> the best supported; Avx2Fma on a CPU without it throws std::runtime_error.
KernelIsa resolve_isa(KernelIsa requested);

using DenseKernel = void (*)(const float* w, const float* b, const float* x, float* y, std::size_t rows,
                             std::size_t cols, bool relu);

// y[r] = sum_c w[r*cols + c] * x[c] + b[r], then max(y, 0) if relu. x and y must not overlap.
void dense_generic(const float* w, const float* b, const float* x, float* y, std::size_t rows,
                   std::size_t cols, bool relu);
void dense_avx2_fma(const float* w, const float* b, const float* x, float* y, std::size_t rows,
                    std::size_t cols, bool relu);

// The kernel for a resolved (non-Auto) ISA.
DenseKernel dense_kernel(KernelIsa resolved);

// Reduced-precision storage: weights as bfloat16 (the upper half of a float32, rounded to nearest even),
// widened to float32 in the kernel and computed in float32. Half the bytes of the float32 weights (the
// 10-1024-512-32-2 network: 1.1 MB instead of 2.2 MB).
std::uint16_t to_bfloat16(float v);
float from_bfloat16(std::uint16_t v);
using DenseBf16Kernel = void (*)(const std::uint16_t* w, const float* b, const float* x, float* y, std::size_t rows,
                                 std::size_t cols, bool relu);
void dense_bf16_generic(const std::uint16_t* w, const float* b, const float* x, float* y, std::size_t rows,
                        std::size_t cols, bool relu);
void dense_avx2_fma_bf16(const std::uint16_t* w, const float* b, const float* x, float* y, std::size_t rows,
                         std::size_t cols, bool relu);
DenseBf16Kernel dense_bf16_kernel(KernelIsa resolved);

}  // namespace dieselmpc::nn
