// Dense layer kernels y = act(W x + b), W row-major [rows][cols], in two variants chosen at run time:
// portable x86-64 (SSE2 baseline) and AVX2+FMA. Plain functions on raw float arrays, deliberately
// without Eigen or any other inline template code: a template instantiated under
// __attribute__((target("avx2,fma"))) and again without it would be one symbol to the linker, which
// keeps either copy, so AVX2 code could leak onto the generic path (or the reverse).
#pragma once

#include <cstddef>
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

}  // namespace dieselmpc::nn
