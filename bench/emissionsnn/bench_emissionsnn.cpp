// EmissionsNN speed: single-sample inference latency with each kernel (what the FMU runs per
// doStep), and training seconds per epoch for the paper's network on a dataset of the paper's size
// (~14000 training rows, batch 40). Figures are reported in docs/emissionsnn.md, never asserted.
#include <benchmark/benchmark.h>

#include <cmath>
#include <vector>

#include "dieselmpc/emissionsnn/mlp_inference.hpp"
#include "dieselmpc/train/gemm.hpp"
#include "dieselmpc/train/mlp_trainer.hpp"

namespace nn = dieselmpc::nn;
namespace tr = dieselmpc::train;

namespace {

#ifdef DIESELMPC_BENCH_GENERIC_GEMM
// bench_emissionsnn_train_portable: the trainer's GEMM limited to the baseline x86-64 kernel.
[[maybe_unused]] const bool generic_gemm = (tr::limit_gemm_isa(tr::GemmIsa::Generic), true);
#endif

[[maybe_unused]] nn::NetworkWeights paper_network() {
  tr::Mlp net = tr::Mlp::zeros({10, 1024, 512, 32, 2}, nn::Activation::Relu, nn::Activation::Linear);
  tr::Rng rng(1);
  tr::init_like_pytorch(net, rng);
  nn::NetworkWeights w;
  net.to_weights(w);
  for (int i = 0; i < 10; ++i) w.inputs.push_back({std::string("x").append(std::to_string(i)), "1", 0.0, 1.0});
  w.outputs = {{"NOx", "ppm", 0.0, 1.0}, {"soot", "%", 0.0, 1.0}};
  return w;
}

// Training data: a smooth function of 10 inputs, z-scored scale.
void synthetic(Eigen::Index n, Eigen::MatrixXf& X, Eigen::MatrixXf& Y) {
  tr::Rng rng(3, tr::RngStream::Synthetic);
  X.resize(10, n);
  Y.resize(2, n);
  for (Eigen::Index j = 0; j < n; ++j) {
    for (int i = 0; i < 10; ++i) X(i, j) = static_cast<float>(rng.normal());
    Y(0, j) = std::tanh(X(0, j) + 0.5f * X(1, j) * X(2, j)) + 0.3f * X(3, j);
    Y(1, j) = std::sin(X(4, j)) - 0.2f * X(5, j) * X(5, j) + 0.1f * X(6, j);
  }
}

void BM_TrainEpoch(benchmark::State& state) {
  Eigen::MatrixXf X, Y, Xv, Yv;
  synthetic(14000, X, Y);
  synthetic(3000, Xv, Yv);
  tr::Mlp net = tr::Mlp::zeros({10, 1024, 512, 32, 2}, nn::Activation::Relu, nn::Activation::Linear);
  tr::Rng rng(1);
  tr::init_like_pytorch(net, rng);
  tr::TrainOptions o;
  o.epochs = 1;
  for (auto _ : state) {
    auto h = tr::train(net, X, Y, Xv, Yv, o);
    benchmark::DoNotOptimize(h.back().val_loss);
  }
  state.counters["rows"] = 14000;
}
BENCHMARK(BM_TrainEpoch)->Unit(benchmark::kMillisecond)->Iterations(3);

#ifndef DIESELMPC_BENCH_TRAIN_ONLY
void BM_Inference(benchmark::State& state, nn::KernelIsa isa, nn::WeightStorage storage) {
  if (isa == nn::KernelIsa::Avx2Fma && !nn::cpu_has_avx2_fma()) {
    state.SkipWithError("CPU without AVX2/FMA");
    return;
  }
  nn::MlpInference m(paper_network(), isa, storage);
  std::vector<double> x(10), y(2);
  double t = 0;
  for (auto _ : state) {
    for (int i = 0; i < 10; ++i) x[i] = std::sin(t + i);  // a new input each call, as in a co-simulation
    t += 0.01;
    m.predict(x, y);
    benchmark::DoNotOptimize(y.data());
  }
}
BENCHMARK_CAPTURE(BM_Inference, generic, nn::KernelIsa::Generic, nn::WeightStorage::Float32)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Inference, avx2_fma, nn::KernelIsa::Avx2Fma, nn::WeightStorage::Float32)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Inference, generic_bf16, nn::KernelIsa::Generic, nn::WeightStorage::BFloat16)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Inference, avx2_fma_bf16, nn::KernelIsa::Avx2Fma, nn::WeightStorage::BFloat16)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Inference, generic_int8, nn::KernelIsa::Generic, nn::WeightStorage::Int8)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Inference, avx2_fma_int8, nn::KernelIsa::Avx2Fma, nn::WeightStorage::Int8)->Unit(benchmark::kMicrosecond);

void BM_LoadWeights(benchmark::State& state) {
  const std::string bytes = nn::serialize_weights(paper_network());
  for (auto _ : state) {
    auto w = nn::parse_weights(bytes, "mem");
    benchmark::DoNotOptimize(w.layers.data());
  }
}
BENCHMARK(BM_LoadWeights)->Unit(benchmark::kMillisecond);
#endif

}  // namespace

BENCHMARK_MAIN();
