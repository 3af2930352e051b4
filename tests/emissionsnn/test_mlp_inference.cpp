// MlpInference: a hand-computed network with z-scoring, errors on bad input, ISA agreement, and no
// heap allocation per predict() call.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <new>
#include <thread>
#include <vector>

#include "dieselmpc/emissionsnn/mlp_inference.hpp"

namespace nn = dieselmpc::nn;

// Counting allocator for this test binary only (not library code). GCC cannot see that the replaced
// operator new pairs with this operator delete.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
static std::atomic<long> g_allocations{0};
void* operator new(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace {

// 2 inputs -> 2 hidden (ReLU) -> 1 output (linear).
nn::NetworkWeights hand_net(nn::Activation out_act = nn::Activation::Linear) {
  nn::NetworkWeights w = nn::make_network({2, 2, 1}, nn::Activation::Relu, out_act);
  w.layers[0].weight = {1.0f, 2.0f, -1.0f, 1.0f};  // rows: [1 2], [-1 1]
  w.layers[0].bias = {0.0f, -0.5f};
  w.layers[1].weight = {2.0f, -3.0f};
  w.layers[1].bias = {0.25f};
  w.inputs = {{"a", "kPa", 100.0, 10.0}, {"b", "rpm", 2000.0, 500.0}};
  w.outputs = {{"NOx", "ppm", 500.0, 200.0}};
  return w;
}

nn::NetworkWeights random_net(std::vector<std::size_t> sizes, unsigned seed) {
  nn::NetworkWeights w = nn::make_network(sizes, nn::Activation::Relu, nn::Activation::Linear);
  std::uint32_t s = seed;
  auto next = [&]() {
    s = s * 1664525u + 1013904223u;
    return (static_cast<float>(s >> 8) / 16777216.0f - 0.5f) * 0.2f;
  };
  for (auto& L : w.layers) {
    for (auto& v : L.weight) v = next();
    for (auto& v : L.bias) v = next();
  }
  // Names built by appending: GCC 12 warns falsely (-Wrestrict, PR 105329) on "x" + std::string.
  auto name = [](char c, std::size_t i) {
    std::string s(1, c);
    s += std::to_string(i);
    return s;
  };
  for (std::size_t i = 0; i < sizes.front(); ++i) w.inputs.push_back({name('x', i), "1", 1.0 * i, 2.0});
  for (std::size_t o = 0; o < sizes.back(); ++o) w.outputs.push_back({name('y', o), "1", 10.0, 3.0});
  return w;
}

}  // namespace

TEST(MlpInference, HandComputedWithZScore) {
  for (auto isa : {nn::KernelIsa::Generic, nn::KernelIsa::Auto}) {
    nn::MlpInference m(hand_net(), isa);
    // x = (120 kPa, 1500 rpm) -> z = (2, -1). Hidden: [1*2 + 2*-1 + 0, -1*2 + 1*-1 - 0.5] = [0, -3.5]
    // -> ReLU [0, 0]; output 0.25 -> 0.25 * 200 + 500 = 550 ppm.
    const double x[] = {120.0, 1500.0};
    double y[1];
    m.predict(x, y);
    EXPECT_NEAR(y[0], 550.0, 1e-9);
    // z = (0, 1): hidden [2, 0.5]; out = 4 - 1.5 + 0.25 = 2.75 -> 2.75*200 + 500 = 1050.
    const double x2[] = {100.0, 2500.0};
    m.predict(x2, y);
    EXPECT_NEAR(y[0], 1050.0, 1e-9);
  }
}

TEST(MlpInference, ReluOutputLayerClampsNormalisedOutput) {
  // The literal reading of the paper's eq. (1) (ReLU on layer 4 too): a negative normalised output
  // becomes 0, i.e. the prediction can never go below the training mean. Supported, not the default.
  nn::MlpInference lin(hand_net(nn::Activation::Linear)), relu(hand_net(nn::Activation::Relu));
  // z = (0, -1): hidden [-2, -1.5] -> [0,0]; out 0.25 either way. z = (1, 0): hidden [1, -1.5] -> [1, 0];
  // out = 2 + 0.25 = 2.25. z = (-1, 2): hidden [3, 2.5]; out = 6 - 7.5 + 0.25 = -1.25.
  const double x[] = {90.0, 3000.0};
  double yl[1], yr[1];
  lin.predict(x, yl);
  relu.predict(x, yr);
  EXPECT_NEAR(yl[0], -1.25 * 200 + 500, 1e-9);
  EXPECT_NEAR(yr[0], 500.0, 1e-9);
}

TEST(MlpInference, NamesAndIndices) {
  nn::MlpInference m(hand_net());
  EXPECT_EQ(m.input_count(), 2u);
  EXPECT_EQ(m.output_count(), 1u);
  EXPECT_EQ(m.input_index("b"), 1u);
  EXPECT_FALSE(m.input_index("c").has_value());
  EXPECT_EQ(m.output_index("NOx"), 0u);
  EXPECT_EQ(m.inputs()[0].unit, "kPa");
}

TEST(MlpInference, NonFiniteInputIsNamedAndOutputUntouched) {
  nn::MlpInference m(hand_net());
  double y[1] = {-7.0};
  const double bad[] = {100.0, std::numeric_limits<double>::quiet_NaN()};
  try {
    m.predict(bad, y);
    FAIL();
  } catch (const nn::InferenceError& e) {
    EXPECT_NE(std::string(e.what()).find("input 'b' is NaN"), std::string::npos) << e.what();
  }
  EXPECT_EQ(y[0], -7.0);
  const double inf[] = {std::numeric_limits<double>::infinity(), 1.0};
  EXPECT_THROW(m.predict(inf, y), nn::InferenceError);
  const double short_x[] = {1.0};
  EXPECT_THROW(m.predict(short_x, y), nn::InferenceError);
}

TEST(MlpInference, InvalidWeightsAreRejected) {
  nn::NetworkWeights w = hand_net();
  w.inputs.pop_back();
  EXPECT_THROW(nn::MlpInference{w}, nn::WeightsError);
  EXPECT_THROW(nn::MlpInference::from_file("/nonexistent/dir/x.weights"), nn::WeightsError);
}

TEST(MlpInference, GenericAndAvx2AgreeOnThePaperNetwork) {
  if (!nn::cpu_has_avx2_fma()) GTEST_SKIP() << "CPU without AVX2/FMA";
  const auto w = random_net({10, 1024, 512, 32, 2}, 7);
  nn::MlpInference g(w, nn::KernelIsa::Generic), a(w, nn::KernelIsa::Avx2Fma);
  EXPECT_EQ(g.isa(), nn::KernelIsa::Generic);
  EXPECT_EQ(a.isa(), nn::KernelIsa::Avx2Fma);
  for (int k = 0; k < 20; ++k) {
    std::vector<double> x(10), yg(2), ya(2);
    for (int i = 0; i < 10; ++i) x[i] = i + 3.0 * std::sin(1.3 * k + i);
    g.predict(x, yg);
    a.predict(x, ya);
    for (int o = 0; o < 2; ++o) EXPECT_NEAR(yg[o], ya[o], 1e-4 * 3.0 * (1 + std::abs(yg[o] - 10) / 3)) << k;
  }
}

// The 2 MiB panel-packed 512 x 1024 layer sits in one 2 MiB-aligned block advised for huge pages (issue 16);
// its contents are the packing of the layer's rows, so the predictions are the row kernel's bit for bit.
TEST(MlpInference, PackedWeightsAreOneHugePageAlignedBlockWithThePackedRows) {
  const auto w = random_net({10, 1024, 512, 32, 2}, 5);
  const nn::MlpInference m(w, nn::KernelIsa::Generic);
  EXPECT_EQ(m.packed_weights(0), nullptr);  // the first layer's input is not a ReLU's
  const nn::WeightBlock* big = m.packed_weights(1);
  ASSERT_NE(big, nullptr);
  ASSERT_EQ(big->size(), 512u * 1024u);
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(big->data()) % (std::uintptr_t{2} << 20), 0u);
#ifdef __linux__
  // madvise(MADV_HUGEPAGE) is EINVAL on a kernel built without transparent huge pages (no sysfs folder).
  if (std::filesystem::exists("/sys/kernel/mm/transparent_hugepage")) {
    EXPECT_TRUE(big->huge_page_advised());
  }
#endif
  std::vector<float> packed(512 * 1024);
  nn::pack_sparse_input_panels(w.layers[1].weight.data(), 512, 1024, packed.data());
  EXPECT_TRUE(std::equal(packed.begin(), packed.end(), big->data()));
  const nn::WeightBlock* small = m.packed_weights(2);
  ASSERT_NE(small, nullptr);
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(small->data()) % 64, 0u);
  EXPECT_FALSE(small->huge_page_advised());  // 64 KiB: not worth a 2 MiB page
}

TEST(MlpInference, PredictDoesNotAllocate) {
  nn::MlpInference m(random_net({10, 1024, 512, 32, 2}, 3));
  std::vector<double> x(10, 0.5), y(2);
  m.predict(x, y);
  const long before = g_allocations.load();
  for (int k = 0; k < 50; ++k) {
    x[k % 10] += 0.01;
    m.predict(x, y);
  }
  EXPECT_EQ(g_allocations.load() - before, 0);
}

TEST(MlpInference, CopiesShareWeightsAndRunInParallel) {
  const nn::MlpInference proto(random_net({10, 64, 32, 2}, 11));
  std::vector<double> expect(2);
  {
    nn::MlpInference m = proto;
    std::vector<double> x(10, 1.0);
    m.predict(x, expect);
  }
  std::vector<std::thread> threads;
  std::atomic<int> mismatches{0};
  for (int t = 0; t < 4; ++t)
    threads.emplace_back([&] {
      nn::MlpInference m = proto;  // own scratch buffers
      EXPECT_EQ(&m.weights(), &proto.weights());
      std::vector<double> x(10, 1.0), y(2);
      for (int k = 0; k < 200; ++k) {
        m.predict(x, y);
        if (y != expect) ++mismatches;
      }
    });
  for (auto& th : threads) th.join();
  EXPECT_EQ(mismatches.load(), 0);
}
