// Single-sample inference latency through the EmissionsNN FMU (fmi2SetReal of the 10 inputs, fmi2DoStep,
// fmi2GetReal of the 2 outputs, through the master's importer), next to the library call the FMU makes (MlpInference::predict) on the
// same weights file, so the difference is the FMI layer's cost per communication step.
// Usage: bench_emissionsnn_fmu [weights file]   (default: the shipped resources/emissionsnn weights)
#include <benchmark/benchmark.h>
#include "dieselmpc/test_paths.hpp"

#include "dieselmpc/emissionsnn/dense_kernels.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "dieselmpc/emissionsnn/mlp_inference.hpp"
#include "dieselmpc/import/fmu.hpp"

namespace nn = dieselmpc::nn;

namespace {

std::string g_weights = DMPC_TEST_RESOURCES_DIR "/emissionsnn/emissions_nn.weights";
const char* const kInputs[10] = {"p_rail", "soi_main", "q_main", "M_e", "N_e", "p_im", "p_em", "maf", "u_egr", "u_vgt"};

// A new operating point per call (as in a co-simulation), inside the map.
void operating_point(double t, std::array<double, 10>& x) {
  const std::array<double, 10> mid = {150, 6, 120, 1000, 1300, 180, 200, 250, 30, 60};
  const std::array<double, 10> amp = {40, 4, 60, 600, 400, 60, 80, 120, 20, 20};
  for (int i = 0; i < 10; ++i) x[i] = mid[i] + amp[i] * std::sin(t + i);
}

// The input of every layer of `m` and its output at operating point p (inputs z-scored as the FMU scores them,
// the layers through the portable float32 kernel): element l is layer l's input, the last one the network's output.
// For each network input, the operating point's entry it takes: a measured input its own, a network with memory's
// lag its source's (settled there; the same arithmetic per evaluation as any other value).
std::vector<std::size_t> point_index(const nn::MlpInference& m) {
  std::vector<std::size_t> k(m.input_count());
  for (std::size_t j = 0; j < k.size(); ++j) {
    const nn::Signal& s = m.inputs()[j];
    const std::string& name = s.is_lag() ? s.lag_source : s.name;
    k[j] = static_cast<std::size_t>(std::find(std::begin(kInputs), std::end(kInputs), name) - std::begin(kInputs));
    if (k[j] == 10) throw std::runtime_error("the network's input '" + s.name + "' is none of the FMU's ten");
  }
  return k;
}

std::vector<std::vector<float>> layer_inputs(const nn::MlpInference& m, const std::array<double, 10>& p) {
  const auto& layers = m.weights().layers;
  std::vector<std::vector<float>> a(layers.size() + 1);
  const std::vector<std::size_t> k = point_index(m);
  a[0].assign(layers[0].in, 0.0f);
  for (std::size_t j = 0; j < k.size(); ++j) a[0][j] = static_cast<float>((p[k[j]] - m.inputs()[j].mean) / m.inputs()[j].std);
  for (std::size_t l = 0; l < layers.size(); ++l) {
    a[l + 1].assign(layers[l].out, 0.0f);
    nn::dense_generic(layers[l].weight.data(), layers[l].bias.data(), a[l].data(), a[l + 1].data(), layers[l].out,
                      layers[l].in, layers[l].activation == nn::Activation::Relu);
  }
  return a;
}

void BM_Library(benchmark::State& state, nn::KernelIsa isa) {
  if (isa == nn::KernelIsa::Avx2Fma && !nn::cpu_has_avx2_fma()) {
    state.SkipWithError("CPU without AVX2/FMA");
    return;
  }
  nn::MlpInference m = nn::MlpInference::from_file(g_weights, isa);
  const std::vector<std::size_t> k = point_index(m);
  std::array<double, 10> p;
  std::vector<double> x(k.size()), y(2);
  double t = 0;
  for (auto _ : state) {
    operating_point(t, p);
    t += 0.01;
    for (std::size_t j = 0; j < k.size(); ++j) x[j] = p[k[j]];
    m.predict(x, y);
    benchmark::DoNotOptimize(y.data());
  }
  // What limits the sparse-input kernels: the share of non-zero inputs of each ReLU-fed layer (the columns
  // whose weights are read) over the same operating points.
  const auto& layers = m.weights().layers;
  std::vector<double> nonzero(layers.size(), 0.0);
  const int samples = 200;
  for (int s = 0; s < samples; ++s) {
    operating_point(0.01 * s, p);
    const std::vector<std::vector<float>> a = layer_inputs(m, p);
    for (std::size_t l = 1; l < layers.size(); ++l)
      nonzero[l] += double(std::count_if(a[l].begin(), a[l].end(), [](float v) { return v != 0.0f; })) / a[l].size();
  }
  for (std::size_t l = 1; l < layers.size(); ++l)
    state.counters["nonzero_in_pct_L" + std::to_string(l + 1)] = 100.0 * nonzero[l] / samples;
}
BENCHMARK_CAPTURE(BM_Library, auto, nn::KernelIsa::Auto)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Library, generic, nn::KernelIsa::Generic)->Unit(benchmark::kMicrosecond);

// The largest layer of the shipped network (512 x 1024, fed by a ReLU) alone through the two float32
// sparse-input kernels the FMU dispatches between (arg 0: AVX2+FMA, 1: AVX-512F), on the hidden activations
// of the same operating points: what the AVX-512 variant (bit-identical) buys.
void BM_SparseLayer(benchmark::State& state) {
  const bool avx512 = state.range(0) != 0;
  if (!nn::cpu_has_avx2_fma() || (avx512 && !nn::cpu_has_avx512f())) {
    state.SkipWithError("CPU without the kernel's instructions");
    return;
  }
  const nn::SparseInputKernel kernel = nn::sparse_input_kernel(nn::KernelIsa::Avx2Fma, avx512);
  nn::MlpInference m = nn::MlpInference::from_file(g_weights, nn::KernelIsa::Generic);
  const auto& layers = m.weights().layers;
  std::size_t big = 1;
  for (std::size_t l = 1; l < layers.size(); ++l)
    if (layers[l].in * layers[l].out > layers[big].in * layers[big].out) big = l;
  const auto& L = layers[big];
  std::vector<float> packed(L.weight.size());
  nn::pack_sparse_input_panels(L.weight.data(), L.out, L.in, packed.data());
  // Its inputs: the ReLU outputs of the layers before it at 64 operating points.
  std::vector<std::vector<float>> inputs;
  std::array<double, 10> p;
  for (int s = 0; s < 64; ++s) {
    operating_point(0.37 * s, p);
    inputs.push_back(layer_inputs(m, p)[big]);
  }
  std::vector<float> y(L.out);
  std::vector<std::uint32_t> scratch(L.in);
  std::size_t k = 0;
  for (auto _ : state) {
    kernel(packed.data(), L.bias.data(), inputs[k++ % inputs.size()].data(), y.data(), L.out, L.in, true,
           scratch.data());
    benchmark::DoNotOptimize(y.data());
  }
}
BENCHMARK(BM_SparseLayer)->Arg(0)->Arg(1)->ArgName("avx512")->Unit(benchmark::kMicrosecond);

void BM_Fmu(benchmark::State& state) {
  // Through the master's importer (master/import: the library dlopen'ed, every call checked), as a
  // co-simulation calls it.
  namespace master = dieselmpc::master;
  std::unique_ptr<master::Instance> in;
  try {
    const auto fmu = master::Fmu::load_extracted(DMPC_TEST_FMU_DIR "/EmissionsNN");
    in = std::make_unique<master::Instance>(fmu, "bench");
    in->set_string("weights", g_weights);
    in->setup_experiment(0.0);
    in->enter_initialization_mode();
    in->exit_initialization_mode();
  } catch (const std::exception& e) {
    state.SkipWithError((std::string("FMU initialisation failed: ") + e.what()).c_str());
    return;
  }
  const auto& md = in->model_description();
  std::array<fmi2ValueReference, 10> in_vr;
  for (int i = 0; i < 10; ++i) in_vr[i] = md.find(kInputs[i])->value_reference;
  const std::array<fmi2ValueReference, 2> out_vr = {md.find("NOx")->value_reference, md.find("soot")->value_reference};
  std::array<double, 10> p;
  std::array<double, 2> y;
  double t = 0;
  for (auto _ : state) {
    operating_point(t, p);
    in->set_real(in_vr.data(), 10, p.data());
    if (in->do_step(t, 0.01) != fmi2OK) {
      std::string log;
      for (const auto& l : in->recent_log()) log += l + "\n";
      state.SkipWithError(("doStep failed: " + log).c_str());
      break;
    }
    t += 0.01;
    in->get_real(out_vr.data(), 2, y.data());
    benchmark::DoNotOptimize(y.data());
  }
}
BENCHMARK(BM_Fmu)->Unit(benchmark::kMicrosecond);

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (argc > 1) g_weights = std::filesystem::absolute(argv[1]).string();
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
