// Master overhead per communication step and per FMU, with the trivial Gain fixture FMU.
//   BM_Master/<n>  : n gains in a chain (v -> g1 -> g2 ... -> gn), Gauss–Seidel, 10^6 steps, no recording
//   BM_MasterIsolated/<n>: BM_Master with every FMU in its own process (isolated mode), 10^5 steps
//   BM_RawFmi/<n>  : the same FMI calls made directly (SetReal, DoStep, GetReal per FMU per step),
//                    the floor no master can go below; master overhead = BM_Master - BM_RawFmi.
// Counters: ns_per_step, ns_per_fmu_step.
#include <benchmark/benchmark.h>
#include "dieselmpc/test_paths.hpp"

#include <filesystem>
#include <fstream>

#include "dieselmpc/algorithm/execution.hpp"
#include "dieselmpc/system/system.hpp"

namespace fs = std::filesystem;
using namespace dieselmpc::master;

namespace {

constexpr double kSteps = 1e6;

fs::path chain_ssd(int n) {
  static fs::path dir = [] {
    fs::path d = fs::temp_directory_path() / ("dmpc-bench-" + std::to_string(::getpid()));
    fs::create_directories(d);
    fs::copy_file(fs::path(DMPC_TEST_FIXTURE_FMU_DIR) / "Gain.fmu", d / "Gain.fmu", fs::copy_options::overwrite_existing);
    return d;
  }();
  fs::path p = dir / ("chain" + std::to_string(n) + ".ssd");
  std::ofstream o(p);
  o << "<?xml version=\"1.0\"?>\n<ssd:SystemStructureDescription version=\"1.0\" name=\"chain\" "
       "xmlns:ssd=\"http://ssp-standard.org/SSP1/SystemStructureDescription\" "
       "xmlns:ssc=\"http://ssp-standard.org/SSP1/SystemStructureCommon\">\n<ssd:System name=\"r\">\n"
       "<ssd:Connectors><ssd:Connector name=\"v\" kind=\"input\"><ssc:Real/></ssd:Connector></ssd:Connectors>\n<ssd:Elements>\n";
  for (int i = 1; i <= n; ++i) o << "<ssd:Component name=\"g" << i << "\" source=\"Gain.fmu\"/>\n";
  o << "</ssd:Elements>\n<ssd:Connections>\n<ssd:Connection startConnector=\"v\" endElement=\"g1\" endConnector=\"u\"/>\n";
  for (int i = 1; i < n; ++i)
    o << "<ssd:Connection startElement=\"g" << i << "\" startConnector=\"y\" endElement=\"g" << i + 1 << "\" endConnector=\"u\"/>\n";
  o << "</ssd:Connections>\n</ssd:System>\n</ssd:SystemStructureDescription>\n";
  return p;
}

void BM_Master(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  System sys = load_ssd(chain_ssd(n), {"g1.k=1.0000001"});
  for (auto _ : state) {
    ExecutionOptions o;
    o.step = 1e-3;
    o.stop = kSteps * 1e-3;
    o.algorithm = state.range(1) ? Algorithm::Jacobi : Algorithm::GaussSeidel;
    Execution exe(sys, o);
    exe.set_input("v", 1.0);
    auto s = exe.run();
    benchmark::DoNotOptimize(exe.values().data());
    if (s.steps != static_cast<std::uint64_t>(kSteps)) state.SkipWithError("wrong step count");
  }
  state.counters["ns_per_step"] = benchmark::Counter(kSteps * state.iterations(), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["ns_per_fmu_step"] =
      benchmark::Counter(kSteps * n * state.iterations(), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

void BM_RawFmi(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  auto fmu = Fmu::load(fs::path(DMPC_TEST_FIXTURE_FMU_DIR) / "Gain.fmu");
  const fmi2ValueReference vu = fmu->variable("u").value_reference, vy = fmu->variable("y").value_reference;
  for (auto _ : state) {
    std::vector<std::unique_ptr<Instance>> in;
    for (int i = 0; i < n; ++i) {
      std::string name = "g";
      name += std::to_string(i);  // built in steps: GCC 12 -Wrestrict misfires on "g" + std::string
      in.push_back(std::make_unique<Instance>(fmu, name));
      in.back()->setup_experiment(0.0);
      in.back()->enter_initialization_mode();
      in.back()->exit_initialization_mode();
    }
    // The calls the master makes, without the master (Instance adds only the status check).
    double v = 1.0;
    for (long k = 0; k < static_cast<long>(kSteps); ++k) {
      const double t = k * 1e-3;
      double x = v;
      for (int i = 0; i < n; ++i) {
        in[i]->set_real(&vu, 1, &x);
        if (in[i]->do_step(t, 1e-3) != fmi2OK) state.SkipWithError("doStep failed");
        in[i]->get_real(&vy, 1, &x);
      }
      benchmark::DoNotOptimize(x);
    }
  }
  state.counters["ns_per_step"] = benchmark::Counter(kSteps * state.iterations(), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["ns_per_fmu_step"] =
      benchmark::Counter(kSteps * n * state.iterations(), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

// Isolated mode (--isolate): each Gain in its own process, every FMI call a round trip over a Unix
// socket. 10^5 steps (the round trips dominate); compare ns_per_fmu_step with BM_Master's.
void BM_MasterIsolated(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  constexpr double kIsolatedSteps = 1e5;
  LoadOptions isolated;
  isolated.isolated = true;
  System sys = load_ssd(chain_ssd(n), {"g1.k=1.0000001"}, isolated);
  for (auto _ : state) {
    ExecutionOptions o;
    o.step = 1e-3;
    o.stop = kIsolatedSteps * 1e-3;
    Execution exe(sys, o);
    exe.set_input("v", 1.0);
    auto s = exe.run();
    benchmark::DoNotOptimize(exe.values().data());
    if (s.steps != static_cast<std::uint64_t>(kIsolatedSteps)) state.SkipWithError("wrong step count");
  }
  state.counters["ns_per_step"] =
      benchmark::Counter(kIsolatedSteps * state.iterations(), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["ns_per_fmu_step"] =
      benchmark::Counter(kIsolatedSteps * n * state.iterations(), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

}  // namespace

BENCHMARK(BM_MasterIsolated)->Arg(1)->Arg(4)->Iterations(1)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime()->UseRealTime();
BENCHMARK(BM_Master)->ArgsProduct({{1, 2, 4, 8}, {0}})->Args({4, 1})->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RawFmi)->Arg(1)->Arg(2)->Arg(4)->Arg(8)->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
