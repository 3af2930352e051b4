// Dense layer kernels y = act(W x + b), W row-major [rows][cols], in two variants chosen at run time:
// portable x86-64 (SSE2 baseline) and AVX2+FMA. Plain functions on raw float arrays, deliberately
// without Eigen or any other inline template code: a template instantiated under
// __attribute__((target("avx2,fma"))) and again without it would be one symbol to the linker, which
// keeps either copy, so AVX2 code could leak onto the generic path (or the reverse).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string_view>
#include <utility>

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

// int8 storage with one scale per row (measured, not the default; issue 16): w ≈ scale[r] · q[r][c] with
// scale[r] = max_c |w[r][c]| / 127 and q rounded to nearest, so a quarter of the float32 bytes (0.55 MB for
// the 10-1024-512-32-2 network). Computed in float32: y[r] = scale[r] · Σ_c q[r][c] x[c] + b[r].
void quantize_int8_rows(const float* w, std::size_t rows, std::size_t cols, std::int8_t* q, float* scale);
using DenseInt8Kernel = void (*)(const std::int8_t* q, const float* scale, const float* b, const float* x, float* y,
                                 std::size_t rows, std::size_t cols, bool relu);
void dense_int8_generic(const std::int8_t* q, const float* scale, const float* b, const float* x, float* y,
                        std::size_t rows, std::size_t cols, bool relu);
void dense_avx2_fma_int8(const std::int8_t* q, const float* scale, const float* b, const float* x, float* y,
                         std::size_t rows, std::size_t cols, bool relu);
DenseInt8Kernel dense_int8_kernel(KernelIsa resolved);

// Layers fed by a ReLU: about half of their inputs are exact zeros, and a zero input contributes nothing,
// so y = W x + b is summed column by column over the non-zero inputs only (the weights of skipped columns
// are never read: the 512x1024 layer is memory-bound, 2 MB of float32 outside the L2 cache). The weights
// are repacked once into row panels of kSparsePanelRows rows (the last panel narrower), each panel column
// by column: element (r, c) of panel p (rows r0 = p*kSparsePanelRows ..) at
// r0*cols + sparse_panel_column(c, cols)*width + (r - r0). The columns are grouped by c mod 16 (the partial
// sum of dense_avx2_fma that meets them; the tail columns past the last whole 8-column chunk stay last), so
// a group streams through memory while the panel's partial sums stay in registers. The float32 kernels
// sum the same partial sums in the same order as dense_generic / dense_avx2_fma: bit-identical results.
inline constexpr std::size_t kSparsePanelRows = 64;

// A block of float32 weights that a kernel streams (issue 16): blocks of at least 1 MiB are aligned to 2 MiB
// and marked for transparent huge pages before they are written (madvise(MADV_HUGEPAGE) on Linux), so the
// 2 MiB panel-packed 512 x 1024 layer sits in one TLB entry instead of 512 (the layer reads ~35 % of its
// columns, spread over every 4 KiB page; in a co-simulation the TLB has been refilled by the plant and the
// MPC between two inferences). Smaller blocks are aligned to a cache line. Where the kernel refuses huge
// pages, ordinary pages: the same contents, the same results. Zero-initialised.
class WeightBlock {
public:
  WeightBlock() = default;
  explicit WeightBlock(std::size_t count);
  // A moved-from block is empty (size 0, no advice), like a default-constructed one: the defaulted moves
  // would null the data but keep the size.
  WeightBlock(WeightBlock&& other) noexcept
      : data_(std::move(other.data_)),
        size_(std::exchange(other.size_, 0)),
        huge_page_advised_(std::exchange(other.huge_page_advised_, false)) {}
  WeightBlock& operator=(WeightBlock&& other) noexcept {
    data_ = std::move(other.data_);
    size_ = std::exchange(other.size_, 0);
    huge_page_advised_ = std::exchange(other.huge_page_advised_, false);
    return *this;
  }
  float* data() { return data_.get(); }
  const float* data() const { return data_.get(); }
  std::size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }
  bool huge_page_advised() const { return huge_page_advised_; }  // the madvise call succeeded

private:
  struct Free {
    void operator()(float* p) const;
  };
  std::unique_ptr<float[], Free> data_;
  std::size_t size_ = 0;
  bool huge_page_advised_ = false;
};
std::size_t sparse_panel_column(std::size_t c, std::size_t cols);
void pack_sparse_input_panels(const float* w, std::size_t rows, std::size_t cols, float* packed);
// nz_scratch: cols entries (the indices of the non-zero inputs).
using SparseInputKernel = void (*)(const float* packed, const float* b, const float* x, float* y, std::size_t rows,
                                   std::size_t cols, bool relu, std::uint32_t* nz_scratch);
void dense_sparse_input_generic(const float* packed, const float* b, const float* x, float* y, std::size_t rows,
                                std::size_t cols, bool relu, std::uint32_t* nz_scratch);
void dense_avx2_fma_sparse_input(const float* packed, const float* b, const float* x, float* y, std::size_t rows,
                                 std::size_t cols, bool relu, std::uint32_t* nz_scratch);
// The AVX2 kernel's arithmetic with 16-lane AVX-512F registers for the full panels (the same fused
// multiply-adds per row: bit for bit dense_avx2_fma_sparse_input). Run-time dispatched: only on a CPU with
// AVX-512F (cpu_has_avx512f), so the portable FMU keeps running on any x86-64.
void dense_avx512_sparse_input(const float* packed, const float* b, const float* x, float* y, std::size_t rows,
                               std::size_t cols, bool relu, std::uint32_t* nz_scratch);
bool cpu_has_avx512f();
// The kernel for a resolved (non-Auto) ISA: the AVX-512 variant of the AVX2 one where the CPU has it.
SparseInputKernel sparse_input_kernel(KernelIsa resolved, bool cpu_avx512f = cpu_has_avx512f());

}  // namespace dieselmpc::nn
