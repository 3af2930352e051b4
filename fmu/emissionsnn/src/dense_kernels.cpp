#include "dieselmpc/emissionsnn/dense_kernels.hpp"

#include <immintrin.h>
#ifdef __linux__
#include <sys/mman.h>
#endif

#include <algorithm>
#include <cmath>
#include <type_traits>
#include <cstdlib>
#include <cstring>
#include <new>
#include <stdexcept>
#include <string>

namespace dieselmpc::nn {

std::string_view to_string(KernelIsa isa) {
  switch (isa) {
    case KernelIsa::Auto: return "auto";
    case KernelIsa::Generic: return "generic";
    case KernelIsa::Avx2Fma: return "avx2+fma";
  }
  return "?";
}

bool cpu_has_avx2_fma() {
  // __builtin_cpu_supports also checks that the OS saves the YMM state (XGETBV), as AVX needs.
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
}

bool cpu_has_avx512f() {
  __builtin_cpu_init();  // checks the OS saves the ZMM state too
  return __builtin_cpu_supports("avx512f");
}

KernelIsa resolve_isa(KernelIsa requested) {
  if (requested == KernelIsa::Auto) return cpu_has_avx2_fma() ? KernelIsa::Avx2Fma : KernelIsa::Generic;
  if (requested == KernelIsa::Avx2Fma && !cpu_has_avx2_fma())
    throw std::runtime_error("EmissionsNN: the AVX2+FMA kernel was requested but this CPU lacks AVX2 or FMA");
  return requested;
}

DenseKernel dense_kernel(KernelIsa resolved) {
  return resolved == KernelIsa::Avx2Fma ? &dense_avx2_fma : &dense_generic;
}

// Four rows at a time so each load of x serves four dot products; eight partial sums per row (two
// SSE registers at the baseline ISA, so eight independent add chains hide the add latency). The
// compiler vectorises the fixed-size inner loops without reassociating anything.
void dense_generic(const float* w, const float* b, const float* x, float* y, std::size_t rows,
                   std::size_t cols, bool relu) {
  constexpr int kLanes = 8;
  auto reduce = [](const float* a) { return ((a[0] + a[4]) + (a[2] + a[6])) + ((a[1] + a[5]) + (a[3] + a[7])); };
  std::size_t r = 0;
  for (; r + 4 <= rows; r += 4) {
    const float* w0 = w + r * cols;
    const float* w1 = w0 + cols;
    const float* w2 = w1 + cols;
    const float* w3 = w2 + cols;
    float a0[kLanes] = {}, a1[kLanes] = {}, a2[kLanes] = {}, a3[kLanes] = {};
    std::size_t c = 0;
    for (; c + kLanes <= cols; c += kLanes) {
      for (int k = 0; k < kLanes; ++k) {
        const float xv = x[c + k];
        a0[k] += w0[c + k] * xv;
        a1[k] += w1[c + k] * xv;
        a2[k] += w2[c + k] * xv;
        a3[k] += w3[c + k] * xv;
      }
    }
    float s0 = reduce(a0), s1 = reduce(a1), s2 = reduce(a2), s3 = reduce(a3);
    for (; c < cols; ++c) {
      s0 += w0[c] * x[c];
      s1 += w1[c] * x[c];
      s2 += w2[c] * x[c];
      s3 += w3[c] * x[c];
    }
    const float out[4] = {s0 + b[r], s1 + b[r + 1], s2 + b[r + 2], s3 + b[r + 3]};
    for (int k = 0; k < 4; ++k) y[r + k] = (relu && !(out[k] > 0.0f)) ? 0.0f : out[k];
  }
  for (; r < rows; ++r) {
    const float* wr = w + r * cols;
    float a[kLanes] = {};
    std::size_t c = 0;
    for (; c + kLanes <= cols; c += kLanes)
      for (int k = 0; k < kLanes; ++k) a[k] += wr[c + k] * x[c + k];
    float s = reduce(a);
    for (; c < cols; ++c) s += wr[c] * x[c];
    s += b[r];
    y[r] = (relu && !(s > 0.0f)) ? 0.0f : s;
  }
}

namespace {

__attribute__((target("avx2,fma"))) inline float hsum256(__m256 v) {
  __m128 lo = _mm256_castps256_ps128(v);
  __m128 hi = _mm256_extractf128_ps(v, 1);
  lo = _mm_add_ps(lo, hi);
  __m128 sh = _mm_movehdup_ps(lo);
  __m128 s = _mm_add_ps(lo, sh);
  sh = _mm_movehl_ps(sh, s);
  s = _mm_add_ss(s, sh);
  return _mm_cvtss_f32(s);
}

// Four horizontal sums at once, result lanes {sum(v0), sum(v1), sum(v2), sum(v3)}.
__attribute__((target("avx2,fma"))) inline __m128 hsum4x256(__m256 v0, __m256 v1, __m256 v2, __m256 v3) {
  __m256 s01 = _mm256_hadd_ps(v0, v1);  // v0[0+1], v0[2+3], v1[0+1], v1[2+3] | same for upper half
  __m256 s23 = _mm256_hadd_ps(v2, v3);
  __m256 s = _mm256_hadd_ps(s01, s23);  // v0 v1 v2 v3 (lower half) | v0 v1 v2 v3 (upper half)
  return _mm_add_ps(_mm256_castps256_ps128(s), _mm256_extractf128_ps(s, 1));
}

}  // namespace

// Four rows x two 8-lane accumulators = eight independent FMA chains, enough to cover FMA latency.
namespace {
// Eight bfloat16 weights widened to float32 (a shift into the upper half).
__attribute__((target("avx2,fma"))) inline __m256 load_bf16x8(const std::uint16_t* p) {
  const __m256i w = _mm256_cvtepu16_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p)));
  return _mm256_castsi256_ps(_mm256_slli_epi32(w, 16));
}
__attribute__((target("avx2,fma"))) inline __m256 load8(const float* p) { return _mm256_loadu_ps(p); }
__attribute__((target("avx2,fma"))) inline __m256 load8(const std::uint16_t* p) { return load_bf16x8(p); }
// Eight int8 weights sign-extended and converted to float32 (exact).
__attribute__((target("avx2,fma"))) inline __m256 load8(const std::int8_t* p) {
  return _mm256_cvtepi32_ps(_mm256_cvtepi8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(p))));
}
inline float widen(float v) { return v; }
inline float widen(std::uint16_t v) { return from_bfloat16(v); }
inline float widen(std::int8_t v) { return static_cast<float>(v); }

// y = W x + b (ReLU optional) for float32, bfloat16 or int8 rows W: four rows x two 8-lane accumulators, the
// column tail in scalar FMAs, the last rows one at a time. One body, so all storages sum in the same order;
// int8 rows multiply the sum by their scale before the bias (scale is null for the other storages).
template <class W>
__attribute__((target("avx2,fma"))) void dense_avx2_fma_rows(const W* w, const float* b, const float* x, float* y,
                                                              std::size_t rows, std::size_t cols, bool relu,
                                                              const float* scale = nullptr) {
  const __m128 zero = _mm_setzero_ps();
  std::size_t r = 0;
  for (; r + 4 <= rows; r += 4) {
    const W* w0 = w + r * cols;
    const W* w1 = w0 + cols;
    const W* w2 = w1 + cols;
    const W* w3 = w2 + cols;
    __m256 a0 = _mm256_setzero_ps(), a1 = _mm256_setzero_ps(), a2 = _mm256_setzero_ps(),
           a3 = _mm256_setzero_ps();
    __m256 c0 = _mm256_setzero_ps(), c1 = _mm256_setzero_ps(), c2 = _mm256_setzero_ps(),
           c3 = _mm256_setzero_ps();
    std::size_t c = 0;
    for (; c + 16 <= cols; c += 16) {
      const __m256 xa = _mm256_loadu_ps(x + c);
      const __m256 xb = _mm256_loadu_ps(x + c + 8);
      a0 = _mm256_fmadd_ps(load8(w0 + c), xa, a0);
      a1 = _mm256_fmadd_ps(load8(w1 + c), xa, a1);
      a2 = _mm256_fmadd_ps(load8(w2 + c), xa, a2);
      a3 = _mm256_fmadd_ps(load8(w3 + c), xa, a3);
      c0 = _mm256_fmadd_ps(load8(w0 + c + 8), xb, c0);
      c1 = _mm256_fmadd_ps(load8(w1 + c + 8), xb, c1);
      c2 = _mm256_fmadd_ps(load8(w2 + c + 8), xb, c2);
      c3 = _mm256_fmadd_ps(load8(w3 + c + 8), xb, c3);
    }
    for (; c + 8 <= cols; c += 8) {
      const __m256 xa = _mm256_loadu_ps(x + c);
      a0 = _mm256_fmadd_ps(load8(w0 + c), xa, a0);
      a1 = _mm256_fmadd_ps(load8(w1 + c), xa, a1);
      a2 = _mm256_fmadd_ps(load8(w2 + c), xa, a2);
      a3 = _mm256_fmadd_ps(load8(w3 + c), xa, a3);
    }
    __m128 s = hsum4x256(_mm256_add_ps(a0, c0), _mm256_add_ps(a1, c1), _mm256_add_ps(a2, c2),
                         _mm256_add_ps(a3, c3));
    alignas(16) float tail[4] = {0, 0, 0, 0};
    for (; c < cols; ++c) {
      const float xv = x[c];
      tail[0] = __builtin_fmaf(widen(w0[c]), xv, tail[0]);
      tail[1] = __builtin_fmaf(widen(w1[c]), xv, tail[1]);
      tail[2] = __builtin_fmaf(widen(w2[c]), xv, tail[2]);
      tail[3] = __builtin_fmaf(widen(w3[c]), xv, tail[3]);
    }
    s = _mm_add_ps(s, _mm_load_ps(tail));
    if constexpr (std::is_same_v<W, std::int8_t>) s = _mm_mul_ps(s, _mm_loadu_ps(scale + r));
    s = _mm_add_ps(s, _mm_loadu_ps(b + r));
    if (relu) s = _mm_max_ps(s, zero);  // max(s, 0): NaN-free inputs are checked by the caller
    _mm_storeu_ps(y + r, s);
  }
  for (; r < rows; ++r) {
    const W* wr = w + r * cols;
    __m256 a = _mm256_setzero_ps();
    std::size_t c = 0;
    for (; c + 8 <= cols; c += 8) a = _mm256_fmadd_ps(load8(wr + c), _mm256_loadu_ps(x + c), a);
    float s = hsum256(a);
    for (; c < cols; ++c) s = __builtin_fmaf(widen(wr[c]), x[c], s);
    if constexpr (std::is_same_v<W, std::int8_t>) s *= scale[r];
    s += b[r];
    y[r] = (relu && !(s > 0.0f)) ? 0.0f : s;
  }
}
}  // namespace

__attribute__((target("avx2,fma"))) void dense_avx2_fma(const float* w, const float* b, const float* x, float* y,
                                                         std::size_t rows, std::size_t cols, bool relu) {
  dense_avx2_fma_rows(w, b, x, y, rows, cols, relu);
}

// The bfloat16 storage (weights widened to float32 as they are loaded).
__attribute__((target("avx2,fma"))) void dense_avx2_fma_bf16(const std::uint16_t* w, const float* b, const float* x,
                                                              float* y, std::size_t rows, std::size_t cols, bool relu) {
  dense_avx2_fma_rows(w, b, x, y, rows, cols, relu);
}

// The int8 storage (weights converted to float32 as they are loaded, the row's scale applied to its sum).
__attribute__((target("avx2,fma"))) void dense_avx2_fma_int8(const std::int8_t* q, const float* scale, const float* b,
                                                              const float* x, float* y, std::size_t rows,
                                                              std::size_t cols, bool relu) {
  dense_avx2_fma_rows(q, b, x, y, rows, cols, relu, scale);
}

void quantize_int8_rows(const float* w, std::size_t rows, std::size_t cols, std::int8_t* q, float* scale) {
  for (std::size_t r = 0; r < rows; ++r) {
    const float* wr = w + r * cols;
    float largest = 0.0f;
    for (std::size_t c = 0; c < cols; ++c) largest = std::max(largest, std::abs(wr[c]));
    const float s = largest > 0.0f ? largest / 127.0f : 1.0f;  // an all-zero row keeps q = 0
    scale[r] = s;
    for (std::size_t c = 0; c < cols; ++c)
      q[r * cols + c] = static_cast<std::int8_t>(std::clamp(std::nearbyint(wr[c] / s), -127.0f, 127.0f));
  }
}

DenseInt8Kernel dense_int8_kernel(KernelIsa resolved) {
  return resolved == KernelIsa::Avx2Fma ? &dense_avx2_fma_int8 : &dense_int8_generic;
}

namespace {
// y = W x + b (ReLU optional) for bfloat16 or int8 rows W at the baseline ISA, one row at a time: eight partial
// sums per row over the whole 8-column chunks, reduced as dense_generic reduces them, the column tail, then
// (int8) the row's scale and the bias. One body for both reduced-precision storages; scale is null for bfloat16.
template <class W>
void dense_generic_rows(const W* w, const float* b, const float* x, float* y, std::size_t rows, std::size_t cols,
                        bool relu, const float* scale = nullptr) {
  for (std::size_t r = 0; r < rows; ++r) {
    const W* wr = w + r * cols;
    float a[8] = {};
    std::size_t c = 0;
    for (; c + 8 <= cols; c += 8)
      for (int k = 0; k < 8; ++k) a[k] += widen(wr[c + k]) * x[c + k];
    float s = ((a[0] + a[4]) + (a[2] + a[6])) + ((a[1] + a[5]) + (a[3] + a[7]));
    for (; c < cols; ++c) s += widen(wr[c]) * x[c];
    if constexpr (std::is_same_v<W, std::int8_t>)
      s = s * scale[r] + b[r];
    else
      s += b[r];
    y[r] = (relu && !(s > 0.0f)) ? 0.0f : s;
  }
}
}  // namespace

void dense_int8_generic(const std::int8_t* q, const float* scale, const float* b, const float* x, float* y,
                        std::size_t rows, std::size_t cols, bool relu) {
  dense_generic_rows(q, b, x, y, rows, cols, relu, scale);
}

std::uint16_t to_bfloat16(float v) {
  std::uint32_t u;
  std::memcpy(&u, &v, sizeof u);
  if ((u & 0x7fffffffu) > 0x7f800000u) return static_cast<std::uint16_t>((u >> 16) | 0x40u);  // NaN stays NaN
  u += 0x7fffu + ((u >> 16) & 1u);  // round to nearest, ties to even
  return static_cast<std::uint16_t>(u >> 16);
}

float from_bfloat16(std::uint16_t v) {
  const std::uint32_t u = static_cast<std::uint32_t>(v) << 16;
  float f;
  std::memcpy(&f, &u, sizeof f);
  return f;
}

DenseBf16Kernel dense_bf16_kernel(KernelIsa resolved) {
  return resolved == KernelIsa::Avx2Fma ? &dense_avx2_fma_bf16 : &dense_bf16_generic;
}

void dense_bf16_generic(const std::uint16_t* w, const float* b, const float* x, float* y, std::size_t rows,
                        std::size_t cols, bool relu) {
  dense_generic_rows(w, b, x, y, rows, cols, relu);
}



WeightBlock::WeightBlock(std::size_t count) : size_(count) {
  if (count == 0) return;
  constexpr std::size_t kHugePage = std::size_t{2} << 20, kLine = 64;
  const std::size_t bytes = count * sizeof(float);
  const bool huge = bytes >= (std::size_t{1} << 20);
  const std::size_t align = huge ? kHugePage : kLine;
  const std::size_t rounded = (bytes + align - 1) / align * align;  // aligned_alloc wants a multiple
  void* p = std::aligned_alloc(align, rounded);
  if (!p) throw std::bad_alloc();
#ifdef __linux__
  if (huge) huge_page_advised_ = madvise(p, rounded, MADV_HUGEPAGE) == 0;  // before the first touch
#endif
  std::memset(p, 0, rounded);
  data_.reset(static_cast<float*>(p));
}

void WeightBlock::Free::operator()(float* p) const { std::free(p); }

std::size_t sparse_panel_column(std::size_t c, std::size_t cols) {
  const std::size_t cols8 = cols - cols % 8;
  if (c >= cols8) return c;
  const std::size_t lane = c % 16, whole = cols8 / 16, half = (cols8 % 16) ? 1 : 0;  // lanes 0-7 may have one more
  const std::size_t before = lane * whole + std::min<std::size_t>(lane, 8) * half;
  return before + c / 16;
}

void pack_sparse_input_panels(const float* w, std::size_t rows, std::size_t cols, float* packed) {
  for (std::size_t r0 = 0; r0 < rows; r0 += kSparsePanelRows) {
    const std::size_t width = std::min(kSparsePanelRows, rows - r0);
    float* panel = packed + r0 * cols;
    for (std::size_t c = 0; c < cols; ++c) {
      float* col = panel + sparse_panel_column(c, cols) * width;
      for (std::size_t i = 0; i < width; ++i) col[i] = w[(r0 + i) * cols + c];
    }
  }
}

SparseInputKernel sparse_input_kernel(KernelIsa resolved, bool cpu_avx512f) {
  if (resolved != KernelIsa::Avx2Fma) return &dense_sparse_input_generic;
  return cpu_avx512f ? &dense_avx512_sparse_input : &dense_avx2_fma_sparse_input;
}

namespace {
constexpr std::size_t kPrefetchAhead = 8;  // columns; a panel column is 256 bytes (four cache lines)
static_assert(kSparsePanelRows * sizeof(float) == 4 * 64);

// The non-zero inputs among the columns c < cols8 (whole 8-column chunks) grouped by c mod classes, each
// group in increasing c: the order in which the row kernels' partial sums meet them. class_end[k] is where
// group k ends in nz. Returns the count.
std::size_t nonzero_by_class(const float* x, std::size_t cols8, std::size_t classes, std::uint32_t* nz,
                             std::size_t* class_end) {
  std::size_t n = 0;
  for (std::size_t k = 0; k < classes; ++k) {
    for (std::size_t c = k; c < cols8; c += classes) {
      nz[n] = static_cast<std::uint32_t>(c);
      n += x[c] != 0.0f ? 1 : 0;
    }
    class_end[k] = n;
  }
  return n;
}
}  // namespace

// dense_generic's order: lane k of every row sums w*x (multiply, then add) over c ≡ k (mod 8) of the whole
// 8-column chunks, the lanes reduce as ((0+4)+(2+6))+((1+5)+(3+7)), the tail columns follow one by one, then
// + b. A skipped zero input would have added w*0 = ±0 to a partial sum that is never -0 (it starts at +0,
// and x + -x = +0): the results are those of dense_generic bit for bit.
void dense_sparse_input_generic(const float* packed, const float* b, const float* x, float* y, std::size_t rows,
                                std::size_t cols, bool relu, std::uint32_t* nz) {
  constexpr std::size_t kLanes = 8;
  const std::size_t cols8 = cols - cols % kLanes;
  std::size_t class_end[kLanes];
  nonzero_by_class(x, cols8, kLanes, nz, class_end);
  for (std::size_t r0 = 0; r0 < rows; r0 += kSparsePanelRows) {
    const std::size_t width = std::min(kSparsePanelRows, rows - r0);
    const float* panel = packed + r0 * cols;
    float acc[kLanes][kSparsePanelRows] = {};
    std::size_t k0 = 0;
    for (std::size_t lane = 0; lane < kLanes; ++lane) {
      float* a = acc[lane];
      for (std::size_t k = k0; k < class_end[lane]; ++k) {
        const float xv = x[nz[k]];
        const float* col = panel + sparse_panel_column(nz[k], cols) * width;
        for (std::size_t i = 0; i < width; ++i) a[i] += col[i] * xv;
      }
      k0 = class_end[lane];
    }
    for (std::size_t i = 0; i < width; ++i) {
      float s = ((acc[0][i] + acc[4][i]) + (acc[2][i] + acc[6][i])) + ((acc[1][i] + acc[5][i]) + (acc[3][i] + acc[7][i]));
      for (std::size_t c = cols8; c < cols; ++c) s += panel[c * width + i] * x[c];
      const float out = s + b[r0 + i];
      y[r0 + i] = (relu && !(out > 0.0f)) ? 0.0f : out;
    }
  }
}

namespace {
// dense_avx2_fma's order for one of its trailing rows (r ≥ rows − rows % 4): one 8-lane FMA sum over
// c ≡ lane (mod 8) of the whole chunks, reduced as hsum256, then the tail columns fused onto it, then + b.
// (Named as a dispatched kernel: it is called only from them, and check_portable_isa.sh allows AVX there.)
__attribute__((target("avx2,fma"))) float dense_avx2_fma_trailing_row(const float* panel, std::size_t width,
                                                                     std::size_t i, const float* x, std::size_t cols,
                                                                     float bias, bool relu) {
  const std::size_t cols8 = cols - cols % 8;
  float lane_sum[8];
  for (std::size_t lane = 0; lane < 8; ++lane) {
    float a = 0.0f;
    for (std::size_t c = lane; c < cols8; c += 8)
      if (x[c] != 0.0f) a = __builtin_fmaf(panel[sparse_panel_column(c, cols) * width + i], x[c], a);
    lane_sum[lane] = a;
  }
  float s = hsum256(_mm256_loadu_ps(lane_sum));
  for (std::size_t c = cols8; c < cols; ++c) s = __builtin_fmaf(panel[c * width + i], x[c], s);
  s += bias;
  return (relu && !(s > 0.0f)) ? 0.0f : s;
}
}  // namespace

// dense_avx2_fma's order for its rows in fours: 16 FMA partial sums per row, lane L over c ≡ L (mod 16)
// of the whole 8-column chunks (two 8-lane accumulators), added pairwise (L, L + 8) and reduced as
// hsum4x256 does (((0+1)+(2+3))+((4+5)+(6+7))), the tail columns' own fused sum added, then + b: the
// partial sums are accumulated class by class in registers (a 64-row panel: eight accumulators) and kept
// in memory between classes. Bit for bit dense_avx2_fma's results (see dense_sparse_input_generic for why
// the skipped zeros change nothing).
namespace {
// One class's partial sums over a full 64-row panel: for the non-zero inputs nz[k .. k_end) (panel
// positions; input q is x_class[(nz[q] - first) * 16]), acc64[i] = fma(col_q[i], x_q, acc64[i]) in q order,
// from 0. The same fused multiply-adds per row whatever the vector width, so the AVX2 and AVX-512 versions
// give the same bits. Not inlined into the caller: the AVX-512 one has its own target.
// Irregular columns, in a co-simulation out of cache (the plant and the MPC ran since): fetch column k's
// successor kPrefetchAhead positions on, its four cache lines (a prefetch is SSE: inlines into either target).
inline void prefetch_column_ahead(const float* panel, const std::uint32_t* nz, std::size_t k, std::size_t n) {
  if (k + kPrefetchAhead < n) {
    const char* ahead = reinterpret_cast<const char*>(panel + nz[k + kPrefetchAhead] * kSparsePanelRows);
    for (int line = 0; line < 4; ++line) _mm_prefetch(ahead + 64 * line, _MM_HINT_T0);
  }
}

using FullPanelSums = void (*)(const float* panel, const std::uint32_t* nz, std::size_t k, std::size_t k_end,
                               std::size_t n, const float* x_class, std::size_t first, float* acc64);

__attribute__((target("avx2,fma"))) inline void dense_avx2_fma_panel_sums(const float* panel, const std::uint32_t* nz,
                                                               std::size_t k, std::size_t k_end, std::size_t n,
                                                               const float* x_class, std::size_t first,
                                                               float* acc64) {
  const __m256 zero = _mm256_setzero_ps();
  __m256 a0 = zero, a1 = zero, a2 = zero, a3 = zero, a4 = zero, a5 = zero, a6 = zero, a7 = zero;
  for (; k < k_end; ++k) {
    prefetch_column_ahead(panel, nz, k, n);
    const __m256 xv = _mm256_broadcast_ss(x_class + (nz[k] - first) * 16);
    const float* col = panel + nz[k] * kSparsePanelRows;
    a0 = _mm256_fmadd_ps(_mm256_loadu_ps(col), xv, a0);
    a1 = _mm256_fmadd_ps(_mm256_loadu_ps(col + 8), xv, a1);
    a2 = _mm256_fmadd_ps(_mm256_loadu_ps(col + 16), xv, a2);
    a3 = _mm256_fmadd_ps(_mm256_loadu_ps(col + 24), xv, a3);
    a4 = _mm256_fmadd_ps(_mm256_loadu_ps(col + 32), xv, a4);
    a5 = _mm256_fmadd_ps(_mm256_loadu_ps(col + 40), xv, a5);
    a6 = _mm256_fmadd_ps(_mm256_loadu_ps(col + 48), xv, a6);
    a7 = _mm256_fmadd_ps(_mm256_loadu_ps(col + 56), xv, a7);
  }
  _mm256_store_ps(acc64, a0);
  _mm256_store_ps(acc64 + 8, a1);
  _mm256_store_ps(acc64 + 16, a2);
  _mm256_store_ps(acc64 + 24, a3);
  _mm256_store_ps(acc64 + 32, a4);
  _mm256_store_ps(acc64 + 40, a5);
  _mm256_store_ps(acc64 + 48, a6);
  _mm256_store_ps(acc64 + 56, a7);
}

// The same with 16-lane registers: a 256-byte panel column is four loads and four FMAs instead of eight.
__attribute__((target("avx512f"))) inline void dense_avx512_panel_sums(const float* panel, const std::uint32_t* nz,
                                                               std::size_t k, std::size_t k_end, std::size_t n,
                                                               const float* x_class, std::size_t first,
                                                               float* acc64) {
  const __m512 zero = _mm512_setzero_ps();
  __m512 a0 = zero, a1 = zero, a2 = zero, a3 = zero;
  for (; k < k_end; ++k) {
    prefetch_column_ahead(panel, nz, k, n);
    const __m512 xv = _mm512_set1_ps(x_class[(nz[k] - first) * 16]);
    const float* col = panel + nz[k] * kSparsePanelRows;
    a0 = _mm512_fmadd_ps(_mm512_loadu_ps(col), xv, a0);
    a1 = _mm512_fmadd_ps(_mm512_loadu_ps(col + 16), xv, a1);
    a2 = _mm512_fmadd_ps(_mm512_loadu_ps(col + 32), xv, a2);
    a3 = _mm512_fmadd_ps(_mm512_loadu_ps(col + 48), xv, a3);
  }
  _mm512_store_ps(acc64, a0);
  _mm512_store_ps(acc64 + 16, a1);
  _mm512_store_ps(acc64 + 32, a2);
  _mm512_store_ps(acc64 + 48, a3);
}

// The panel sums are a template parameter, not a function pointer (128 indirect calls per 512 x 1024 layer):
// this body is always inlined into its two entry points below, and the AVX-512 one's target lets its panel
// sums inline there too (a function of target avx2,fma cannot inline an avx512f one itself).
template <FullPanelSums full_panel_sums>
__attribute__((target("avx2,fma"), always_inline)) inline void dense_avx2_fma_sparse_rows(
    const float* packed, const float* b, const float* x, float* y, std::size_t rows, std::size_t cols, bool relu,
    std::uint32_t* nz) {
  constexpr std::size_t kClasses = 16;
  const std::size_t cols8 = cols - cols % 8;
  const std::size_t rows4 = rows - rows % 4;
  // The non-zero inputs by lane (c mod 16), stored as their panel positions (what the loads and the
  // prefetch need; c = 16 (position − the lane's first) + lane).
  std::size_t class_end[kClasses], class_first[kClasses];
  std::size_t n = 0;
  for (std::size_t cls = 0; cls < kClasses; ++cls) {
    class_first[cls] = sparse_panel_column(cls, cols);
    for (std::size_t c = cls, pos = class_first[cls]; c < cols8; c += kClasses, ++pos) {
      nz[n] = static_cast<std::uint32_t>(pos);
      n += x[c] != 0.0f ? 1 : 0;
    }
    class_end[cls] = n;
  }
  const __m256 zero = _mm256_setzero_ps();
  alignas(64) float acc[kClasses][kSparsePanelRows];
  for (std::size_t r0 = 0; r0 < rows; r0 += kSparsePanelRows) {
    const std::size_t width = std::min(kSparsePanelRows, rows - r0);
    const float* panel = packed + r0 * cols;
    if (r0 < rows4) {
      std::size_t k = 0;
      for (std::size_t cls = 0; cls < kClasses; ++cls) {
        const std::size_t k_end = class_end[cls];
        const std::size_t first = class_first[cls];
        auto input = [&](std::size_t q) { return x + (nz[q] - first) * kClasses + cls; };
        if (width == kSparsePanelRows) {
          full_panel_sums(panel, nz, k, k_end, n, x + cls, first, acc[cls]);
          k = k_end;
        } else {
          std::size_t i = 0;
          for (; i + 8 <= width; i += 8) {
            __m256 a = zero;
            for (std::size_t q = k; q < k_end; ++q)
              a = _mm256_fmadd_ps(_mm256_loadu_ps(panel + nz[q] * width + i), _mm256_broadcast_ss(input(q)), a);
            _mm256_store_ps(acc[cls] + i, a);
          }
          for (; i < width; ++i) {
            float a = 0.0f;
            for (std::size_t q = k; q < k_end; ++q)
              a = __builtin_fmaf(panel[nz[q] * width + i], *input(q), a);
            acc[cls][i] = a;
          }
          k = k_end;
        }
      }
    }
    std::size_t i = 0;
    if (cols8 == cols)  // no tail columns: eight rows at a time, the same additions lane by lane
      for (; i + 8 <= width && r0 + i + 8 <= rows4; i += 8) {
        __m256 s[8];
        for (std::size_t lane = 0; lane < 8; ++lane)
          s[lane] = _mm256_add_ps(_mm256_load_ps(acc[lane] + i), _mm256_load_ps(acc[lane + 8] + i));
        __m256 sum = _mm256_add_ps(_mm256_add_ps(_mm256_add_ps(s[0], s[1]), _mm256_add_ps(s[2], s[3])),
                                   _mm256_add_ps(_mm256_add_ps(s[4], s[5]), _mm256_add_ps(s[6], s[7])));
        sum = _mm256_add_ps(_mm256_add_ps(sum, zero), _mm256_loadu_ps(b + r0 + i));  // + tail (0), + b
        if (relu) sum = _mm256_max_ps(sum, zero);
        _mm256_storeu_ps(y + r0 + i, sum);
      }
    for (; i < width; ++i) {
      const std::size_t r = r0 + i;
      if (r >= rows4) {
        y[r] = dense_avx2_fma_trailing_row(panel, width, i, x, cols, b[r], relu);
        continue;
      }
      float s[8];
      for (std::size_t lane = 0; lane < 8; ++lane) s[lane] = acc[lane][i] + acc[lane + 8][i];
      float sum = ((s[0] + s[1]) + (s[2] + s[3])) + ((s[4] + s[5]) + (s[6] + s[7]));
      float tail = 0.0f;
      for (std::size_t c = cols8; c < cols; ++c) tail = __builtin_fmaf(panel[c * width + i], x[c], tail);  // tail: in place
      sum = (sum + tail) + b[r];
      y[r] = relu ? _mm_cvtss_f32(_mm_max_ss(_mm_set_ss(sum), _mm_setzero_ps())) : sum;
    }
  }
}

}  // namespace

__attribute__((target("avx2,fma"))) void dense_avx2_fma_sparse_input(const float* packed, const float* b,
                                                                 const float* x, float* y, std::size_t rows,
                                                                 std::size_t cols, bool relu, std::uint32_t* nz) {
  dense_avx2_fma_sparse_rows<&dense_avx2_fma_panel_sums>(packed, b, x, y, rows, cols, relu, nz);
}

// Run only where __builtin_cpu_supports("avx512f") (sparse_input_kernel). The same operations in the same
// order as the AVX2 entry point (no reassociation or contraction is allowed), so the same bits.
__attribute__((target("avx2,fma,avx512f"))) void dense_avx512_sparse_input(const float* packed, const float* b,
                                                                        const float* x, float* y, std::size_t rows,
                                                                        std::size_t cols, bool relu,
                                                                        std::uint32_t* nz) {
  dense_avx2_fma_sparse_rows<&dense_avx512_panel_sums>(packed, b, x, y, rows, cols, relu, nz);
}

}  // namespace dieselmpc::nn
