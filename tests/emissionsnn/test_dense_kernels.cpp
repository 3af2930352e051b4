// The two dense kernels against hand-computed values, a double-precision reference, and each other.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <utility>
#include <vector>

#include "dieselmpc/emissionsnn/dense_kernels.hpp"

namespace nn = dieselmpc::nn;

namespace {

struct Case {
  std::size_t rows, cols;
  std::vector<float> w, b, x;
};

// Deterministic pseudo-random values in [-1, 1) (a 32-bit LCG; the values only need to be varied).
Case make_case(std::size_t rows, std::size_t cols, std::uint32_t seed) {
  Case c{rows, cols, std::vector<float>(rows * cols), std::vector<float>(rows), std::vector<float>(cols)};
  std::uint32_t s = seed * 2654435761u + 1;
  auto next = [&]() {
    s = s * 1664525u + 1013904223u;
    return static_cast<float>(s >> 8) * (2.0f / 16777216.0f) - 1.0f;
  };
  for (auto& v : c.w) v = next();
  for (auto& v : c.b) v = next();
  for (auto& v : c.x) v = next();
  return c;
}

// Double-precision reference and the magnitude sum_c |w x| + |b| that bounds float rounding error.
void reference(const Case& c, bool relu, std::vector<double>& y, std::vector<double>& scale) {
  y.assign(c.rows, 0.0);
  scale.assign(c.rows, 0.0);
  for (std::size_t r = 0; r < c.rows; ++r) {
    double s = c.b[r], m = std::abs(c.b[r]);
    for (std::size_t k = 0; k < c.cols; ++k) {
      s += double(c.w[r * c.cols + k]) * c.x[k];
      m += std::abs(double(c.w[r * c.cols + k]) * c.x[k]);
    }
    y[r] = relu ? std::max(s, 0.0) : s;
    scale[r] = m;
  }
}

void check_against_reference(nn::DenseKernel k, const char* name) {
  for (std::size_t rows : {1u, 2u, 3u, 4u, 5u, 7u, 9u, 32u, 33u})
    for (std::size_t cols : {1u, 2u, 7u, 8u, 9u, 15u, 16u, 17u, 31u, 40u}) {
      for (bool relu : {false, true}) {
        const Case c = make_case(rows, cols, static_cast<std::uint32_t>(rows * 100 + cols));
        std::vector<float> y(rows, 12345.0f);
        k(c.w.data(), c.b.data(), c.x.data(), y.data(), rows, cols, relu);
        std::vector<double> ref, scale;
        reference(c, relu, ref, scale);
        for (std::size_t r = 0; r < rows; ++r)
          ASSERT_NEAR(y[r], ref[r], 4e-7 * (cols + 1) * scale[r] + 1e-30)
              << name << " rows " << rows << " cols " << cols << " relu " << relu << " r " << r;
      }
    }
}

}  // namespace

TEST(DenseKernels, GenericHandComputed) {
  // W = [1 2 3; -4 5 -6], b = [0.5, -1], x = [1, -1, 2]:
  // row 0: 1 - 2 + 6 + 0.5 = 5.5; row 1: -4 - 5 - 12 - 1 = -22 (ReLU -> 0).
  const float w[] = {1, 2, 3, -4, 5, -6}, b[] = {0.5f, -1.0f}, x[] = {1, -1, 2};
  float y[2];
  nn::dense_generic(w, b, x, y, 2, 3, false);
  EXPECT_EQ(y[0], 5.5f);
  EXPECT_EQ(y[1], -22.0f);
  nn::dense_generic(w, b, x, y, 2, 3, true);
  EXPECT_EQ(y[0], 5.5f);
  EXPECT_EQ(y[1], 0.0f);
}

TEST(DenseKernels, GenericMatchesDoubleReference) { check_against_reference(&nn::dense_generic, "generic"); }

TEST(DenseKernels, Avx2MatchesDoubleReference) {
  if (!nn::cpu_has_avx2_fma()) GTEST_SKIP() << "CPU without AVX2/FMA";
  check_against_reference(&nn::dense_avx2_fma, "avx2");
}

TEST(DenseKernels, GenericAndAvx2AgreeOnThePaperLayers) {
  if (!nn::cpu_has_avx2_fma()) GTEST_SKIP() << "CPU without AVX2/FMA";
  const std::size_t shapes[][2] = {{1024, 10}, {512, 1024}, {32, 512}, {2, 32}};
  for (const auto& s : shapes) {
    const Case c = make_case(s[0], s[1], static_cast<std::uint32_t>(s[0] + s[1]));
    std::vector<float> yg(s[0]), ya(s[0]);
    nn::dense_generic(c.w.data(), c.b.data(), c.x.data(), yg.data(), s[0], s[1], true);
    nn::dense_avx2_fma(c.w.data(), c.b.data(), c.x.data(), ya.data(), s[0], s[1], true);
    std::vector<double> ref, scale;
    reference(c, true, ref, scale);
    for (std::size_t r = 0; r < s[0]; ++r)
      ASSERT_NEAR(yg[r], ya[r], 2 * 4e-7 * (s[1] + 1) * scale[r]) << s[0] << "x" << s[1] << " row " << r;
  }
}

TEST(DenseKernels, Dispatch) {
  EXPECT_EQ(nn::resolve_isa(nn::KernelIsa::Generic), nn::KernelIsa::Generic);
  EXPECT_EQ(nn::dense_kernel(nn::KernelIsa::Generic), &nn::dense_generic);
  if (nn::cpu_has_avx2_fma()) {
    EXPECT_EQ(nn::resolve_isa(nn::KernelIsa::Auto), nn::KernelIsa::Avx2Fma);
    EXPECT_EQ(nn::dense_kernel(nn::KernelIsa::Avx2Fma), &nn::dense_avx2_fma);
  } else {
    EXPECT_EQ(nn::resolve_isa(nn::KernelIsa::Auto), nn::KernelIsa::Generic);
    EXPECT_THROW(nn::resolve_isa(nn::KernelIsa::Avx2Fma), std::runtime_error);
  }
}

// bfloat16 storage: the rounding against hand values (ties to even, NaN kept), and both bf16 kernels
// against a double-precision product with the widened weights, on odd sizes (tails) and a paper layer.
TEST(DenseKernels, Bfloat16RoundingAndKernels) {
  EXPECT_EQ(nn::to_bfloat16(1.0f), 0x3f80);
  EXPECT_EQ(nn::from_bfloat16(0x3f80), 1.0f);
  EXPECT_EQ(nn::to_bfloat16(1.0f + 1.0f / 256), 0x3f80);  // exactly half an ulp above 1: ties to even (down)
  EXPECT_EQ(nn::to_bfloat16(1.0f + 3.0f / 256), 0x3f82);  // half an ulp above 1 + 2^-7: to even (up)
  EXPECT_EQ(nn::to_bfloat16(-2.5f), 0xc020);
  EXPECT_TRUE(std::isnan(nn::from_bfloat16(nn::to_bfloat16(std::nanf("")))));
  for (const auto& [rows, cols] : std::vector<std::pair<std::size_t, std::size_t>>{{7, 13}, {33, 31}, {512, 1024}}) {
    std::vector<std::uint16_t> w(rows * cols);
    std::vector<float> b(rows), x(cols), y(rows);
    for (std::size_t i = 0; i < w.size(); ++i) w[i] = nn::to_bfloat16(std::sin(0.37f * static_cast<float>(i)) * 0.1f);
    for (std::size_t r = 0; r < rows; ++r) b[r] = 0.01f * static_cast<float>(r % 5) - 0.02f;
    for (std::size_t c = 0; c < cols; ++c) x[c] = std::cos(0.11f * static_cast<float>(c));
    std::vector<nn::DenseBf16Kernel> kernels{&nn::dense_bf16_generic};
    if (nn::cpu_has_avx2_fma()) kernels.push_back(&nn::dense_avx2_fma_bf16);
    for (auto kernel : kernels) {
      kernel(w.data(), b.data(), x.data(), y.data(), rows, cols, true);
      for (std::size_t r = 0; r < rows; ++r) {
        double ref = b[r], mag = std::abs(b[r]);
        for (std::size_t c = 0; c < cols; ++c) {
          ref += static_cast<double>(nn::from_bfloat16(w[r * cols + c])) * x[c];
          mag += std::abs(static_cast<double>(nn::from_bfloat16(w[r * cols + c])) * x[c]);
        }
        ASSERT_NEAR(y[r], std::max(ref, 0.0), 1e-6 * mag + 1e-7) << rows << "x" << cols << " row " << r;
      }
    }
  }
}

// int8 storage with per-row scales: the quantisation against hand values (scale = max |w| / 127, rounding to
// nearest, an all-zero row), and both int8 kernels against a double-precision product with the dequantised
// weights scale · q, on odd sizes (tails) and a paper layer.
TEST(DenseKernels, Int8QuantisationAndKernels) {
  {
    const float w[2 * 3] = {0.5f, -1.27f, 0.3f, 0.0f, 0.0f, 0.0f};
    std::int8_t q[6];
    float scale[2];
    nn::quantize_int8_rows(w, 2, 3, q, scale);
    EXPECT_FLOAT_EQ(scale[0], 1.27f / 127.0f);
    EXPECT_EQ(q[0], 50);
    EXPECT_EQ(q[1], -127);
    EXPECT_EQ(q[2], 30);
    EXPECT_EQ(scale[1], 1.0f);
    EXPECT_EQ(q[3], 0);
  }
  for (const auto& [rows, cols] : std::vector<std::pair<std::size_t, std::size_t>>{{7, 13}, {33, 31}, {512, 1024}}) {
    std::vector<float> wf(rows * cols), scale(rows), b(rows), x(cols), y(rows);
    std::vector<std::int8_t> q(rows * cols);
    for (std::size_t i = 0; i < wf.size(); ++i) wf[i] = std::sin(0.37f * static_cast<float>(i)) * 0.1f;
    nn::quantize_int8_rows(wf.data(), rows, cols, q.data(), scale.data());
    for (std::size_t r = 0; r < rows; ++r) b[r] = 0.01f * static_cast<float>(r % 5) - 0.02f;
    for (std::size_t c = 0; c < cols; ++c) x[c] = std::cos(0.11f * static_cast<float>(c));
    std::vector<nn::DenseInt8Kernel> kernels{&nn::dense_int8_generic};
    if (nn::cpu_has_avx2_fma()) kernels.push_back(&nn::dense_avx2_fma_int8);
    for (auto kernel : kernels) {
      kernel(q.data(), scale.data(), b.data(), x.data(), y.data(), rows, cols, true);
      for (std::size_t r = 0; r < rows; ++r) {
        double ref = b[r], mag = std::abs(b[r]), quant_err = 0;
        for (std::size_t c = 0; c < cols; ++c) {
          const double wq = static_cast<double>(scale[r]) * q[r * cols + c];
          ref += wq * x[c];
          mag += std::abs(wq * x[c]);
          quant_err = std::max(quant_err, std::abs(wq - wf[r * cols + c]));
        }
        ASSERT_LE(quant_err, 0.5001 * scale[r]) << "row " << r;  // rounding to nearest: half a step at most
        ASSERT_NEAR(y[r], std::max(ref, 0.0), 1e-6 * mag + 1e-7) << rows << "x" << cols << " row " << r;
      }
    }
  }
}

// The sparse-input kernels (panel-packed weights, zero inputs skipped) against the double reference, on
// inputs with about half exact zeros (as after a ReLU), all zeros, and none; shapes across panel edges.
TEST(DenseKernels, SparseInputKernelsMatchDoubleReference) {
  std::vector<std::pair<nn::SparseInputKernel, const char*>> kernels = {{&nn::dense_sparse_input_generic, "generic"}};
  if (nn::cpu_has_avx2_fma()) kernels.emplace_back(&nn::dense_avx2_fma_sparse_input, "avx2");
  if (nn::cpu_has_avx2_fma() && nn::cpu_has_avx512f()) kernels.emplace_back(&nn::dense_avx512_sparse_input, "avx512");
  for (const auto& [kernel, name] : kernels)
    for (std::size_t rows : {1u, 2u, 7u, 8u, 9u, 32u, 63u, 64u, 65u, 136u, 512u})
      for (std::size_t cols : {1u, 3u, 16u, 33u, 1024u})
        for (int zeros : {0, 1, 2}) {  // none, every other (by sign), all
          Case c = make_case(rows, cols, static_cast<std::uint32_t>(rows * 7 + cols + zeros));
          for (auto& v : c.x)
            if (zeros == 2 || (zeros == 1 && v < 0)) v = 0.0f;
          std::vector<float> packed(rows * cols);
          nn::pack_sparse_input_panels(c.w.data(), rows, cols, packed.data());
          std::vector<std::uint32_t> scratch(cols);
          for (bool relu : {false, true}) {
            std::vector<float> y(rows, 12345.0f);
            kernel(packed.data(), c.b.data(), c.x.data(), y.data(), rows, cols, relu, scratch.data());
            std::vector<double> ref, scale;
            reference(c, relu, ref, scale);
            for (std::size_t r = 0; r < rows; ++r)
              ASSERT_NEAR(y[r], ref[r], 4e-7 * (cols + 1) * scale[r] + 1e-30)
                  << name << " rows " << rows << " cols " << cols << " zeros " << zeros << " relu " << relu << " r " << r;
          }
        }
}

TEST(DenseKernels, SparseInputPanelLayout) {
  // 70 x 3: one full panel of 64 rows, one of 6; element (r, c) at r0*cols + position(c)*width + (r - r0).
  const std::size_t rows = 70, cols = 3;
  std::vector<float> w(rows * cols), packed(rows * cols);
  for (std::size_t i = 0; i < w.size(); ++i) w[i] = static_cast<float>(i);
  nn::pack_sparse_input_panels(w.data(), rows, cols, packed.data());
  // 3 columns: all tail (no whole 8-column chunk), in place.
  EXPECT_EQ(packed[0 * 64 + 5], w[5 * cols + 0]);
  EXPECT_EQ(packed[2 * 64 + 63], w[63 * cols + 2]);
  EXPECT_EQ(packed[64 * cols + 1 * 6 + 4], w[68 * cols + 1]);
  // Whole chunks grouped by c mod 16: 40 columns = 2 x 16 + 8, lanes 0-7 hold 3 columns, lanes 8-15 two.
  EXPECT_EQ(nn::sparse_panel_column(0, 40), 0u);
  EXPECT_EQ(nn::sparse_panel_column(16, 40), 1u);
  EXPECT_EQ(nn::sparse_panel_column(32, 40), 2u);
  EXPECT_EQ(nn::sparse_panel_column(1, 40), 3u);
  EXPECT_EQ(nn::sparse_panel_column(8, 40), 24u);
  EXPECT_EQ(nn::sparse_panel_column(24, 40), 25u);
  EXPECT_EQ(nn::sparse_panel_column(15, 40), 38u);
  EXPECT_EQ(nn::sparse_panel_column(31, 40), 39u);
  EXPECT_EQ(nn::sparse_panel_column(9, 42), 26u);  // 42: one more tail column pair, the chunks as for 40
  EXPECT_EQ(nn::sparse_panel_column(41, 42), 41u);
  EXPECT_EQ(nn::sparse_input_kernel(nn::KernelIsa::Generic), &nn::dense_sparse_input_generic);
  // The AVX-512 variant only where the CPU has AVX-512F: without it the AVX2 kernel (and the generic one
  // on a baseline x86-64 CPU, where Auto resolves to Generic).
  EXPECT_EQ(nn::sparse_input_kernel(nn::KernelIsa::Avx2Fma, false), &nn::dense_avx2_fma_sparse_input);
  EXPECT_EQ(nn::sparse_input_kernel(nn::KernelIsa::Avx2Fma, true), &nn::dense_avx512_sparse_input);
  EXPECT_EQ(nn::sparse_input_kernel(nn::KernelIsa::Generic, true), &nn::dense_sparse_input_generic);
  EXPECT_EQ(nn::sparse_input_kernel(nn::KernelIsa::Avx2Fma), nn::cpu_has_avx512f() ? &nn::dense_avx512_sparse_input
                                                                                   : &nn::dense_avx2_fma_sparse_input);
}

// The float32 sparse-input kernels give the row kernels' results bit for bit (same partial sums in the same
// order, the skipped zeros adding nothing), so the shipped network's outputs (and the LPV tables identified
// from them) do not change: paper layers and odd shapes (trailing rows, tail columns), with zero inputs.
TEST(DenseKernels, SparseInputKernelsEqualTheRowKernelsBitForBit) {
  std::vector<std::pair<nn::SparseInputKernel, nn::DenseKernel>> pairs = {{&nn::dense_sparse_input_generic, &nn::dense_generic}};
  if (nn::cpu_has_avx2_fma()) pairs.emplace_back(&nn::dense_avx2_fma_sparse_input, &nn::dense_avx2_fma);
  if (nn::cpu_has_avx2_fma() && nn::cpu_has_avx512f()) pairs.emplace_back(&nn::dense_avx512_sparse_input, &nn::dense_avx2_fma);
  const std::size_t shapes[][2] = {{1024, 10}, {512, 1024}, {32, 512}, {2, 32}, {70, 37}, {3, 9}, {65, 24}, {9, 8}};
  for (const auto& [sparse, dense] : pairs)
    for (const auto& sh : shapes)
      for (int zeros : {0, 1, 2}) {
        Case c = make_case(sh[0], sh[1], static_cast<std::uint32_t>(sh[0] * 3 + sh[1] + zeros));
        for (auto& v : c.x)
          if (zeros == 2 || (zeros == 1 && v < 0)) v = 0.0f;
        std::vector<float> packed(c.w.size());
        nn::pack_sparse_input_panels(c.w.data(), sh[0], sh[1], packed.data());
        std::vector<std::uint32_t> scratch(sh[1]);
        for (bool relu : {false, true}) {
          std::vector<float> ys(sh[0], 1.0f), yd(sh[0], 2.0f);
          sparse(packed.data(), c.b.data(), c.x.data(), ys.data(), sh[0], sh[1], relu, scratch.data());
          dense(c.w.data(), c.b.data(), c.x.data(), yd.data(), sh[0], sh[1], relu);
          for (std::size_t r = 0; r < sh[0]; ++r)
            ASSERT_EQ(std::memcmp(&ys[r], &yd[r], sizeof(float)), 0)
                << sh[0] << "x" << sh[1] << " zeros " << zeros << " relu " << relu << " row " << r << ": " << ys[r]
                << " vs " << yd[r];
        }
      }
}

// A moved-from weight block is empty like a default-constructed one (the defaulted moves nulled the data but
// kept the size, so a moved-from block claimed to hold weights); the block moved into keeps the contents.
TEST(DenseKernels, MovedFromWeightBlockIsEmpty) {
  nn::WeightBlock a(300 * 1024);  // >= 1 MiB: the huge-page path
  ASSERT_FALSE(a.empty());
  a.data()[7] = 2.5f;
  const float* contents = a.data();
  const bool advised = a.huge_page_advised();
  nn::WeightBlock b(std::move(a));
  EXPECT_TRUE(a.empty());  // NOLINT(bugprone-use-after-move): the moved-from state is what is tested
  EXPECT_EQ(a.size(), 0u);
  EXPECT_EQ(a.data(), nullptr);
  EXPECT_FALSE(a.huge_page_advised());
  EXPECT_EQ(b.size(), 300u * 1024u);
  EXPECT_EQ(b.data(), contents);
  EXPECT_EQ(b.data()[7], 2.5f);
  EXPECT_EQ(b.huge_page_advised(), advised);

  nn::WeightBlock c(16);
  c = std::move(b);
  EXPECT_TRUE(b.empty());  // NOLINT(bugprone-use-after-move)
  EXPECT_EQ(b.data(), nullptr);
  EXPECT_FALSE(b.huge_page_advised());
  EXPECT_EQ(c.size(), 300u * 1024u);
  EXPECT_EQ(c.data(), contents);
  EXPECT_EQ(c.huge_page_advised(), advised);
}
