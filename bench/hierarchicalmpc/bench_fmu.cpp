// Per-step cost of the HierarchicalMPC FMU (fmi2DoStep through the C API) in closed loop with the
// DieselAirpath FMU, Gauss-Seidel by hand (controller first, as the master orders them): 1700 rpm, fuel
// demand alternating 170/180 mg every 2 s, communication step 0.01 s. The table is the plant-linearised
// stand-in of the FMU tests until resources/lpv/lpv_tables.txt exists.
#include <benchmark/benchmark.h>
#include "dieselmpc/test_paths.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <vector>
#include <filesystem>
#include <memory>
#include <string>
#include <unistd.h>

#include "dieselmpc/import/fmu.hpp"
#include "dieselmpc/lpv/lpv_file.hpp"
#include "dieselmpc/hierarchicalmpc/reference/plant_lpv.hpp"

namespace fs = std::filesystem;
namespace ms = dieselmpc::master;

namespace {
struct Loop {
  std::shared_ptr<ms::Fmu> mpc_fmu = ms::Fmu::load_extracted(DMPC_TEST_FMU_DIR "/HierarchicalMPC", "HierarchicalMPC");
  std::shared_ptr<ms::Fmu> plant_fmu = ms::Fmu::load_extracted(DMPC_TEST_FMU_DIR "/DieselAirpath", "DieselAirpath");
  std::unique_ptr<ms::Instance> mpc, plant;
  double t = 0;
  Loop(const std::string& lpv, bool empc) {
    mpc = std::make_unique<ms::Instance>(mpc_fmu, "mpc");
    plant = std::make_unique<ms::Instance>(plant_fmu, "plant");
    mpc->set_string("lpv_file", lpv);
    mpc->set_boolean("empc_enabled", empc);
    mpc->set_real("eta", 1e-2);  // EMPC-B
    plant->set_boolean("init_from_inputs", true);
    plant->set_boolean("actuator_dynamics", false);
    mpc->set_real("N_e", 1700);
    mpc->set_real("w_inj_trg", 170);
    mpc->set_real("NOx", 500);
    mpc->set_real("soot", 1);
    for (auto* i : {mpc.get(), plant.get()}) {
      i->setup_experiment(0);
      i->enter_initialization_mode();
    }
    mpc->set_real("p_im", 266);
    mpc->set_real("chi_egr", 17);
    feed_plant();
    plant->exit_initialization_mode();
    mpc->exit_initialization_mode();
  }
  void feed_plant() {
    plant->set_real("N_e", 1700);
    plant->set_real("w_inj", mpc->get_real("w_inj_adj"));
    plant->set_real("u_egr", mpc->get_real("u_egr"));
    plant->set_real("u_vgt", mpc->get_real("u_vgt"));
  }
  // Returns the wall time of the controller's doStep alone.
  double step() {
    mpc->set_real("w_inj_trg", std::fmod(t, 4.0) < 2.0 ? 170 : 180);
    mpc->set_real("p_im", plant->get_real("p_im"));
    mpc->set_real("chi_egr", plant->get_real("chi_egr"));
    const auto a = std::chrono::steady_clock::now();
    if (mpc->do_step(t, 0.01) > fmi2Warning) throw std::runtime_error("HierarchicalMPC doStep failed");
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - a).count();
    feed_plant();
    if (plant->do_step(t, 0.01) > fmi2Warning) throw std::runtime_error("DieselAirpath doStep failed");
    t += 0.01;
    return dt;
  }
};

const std::string& table_file() {
  static const std::string f = [] {
    const fs::path p = fs::temp_directory_path() / ("hmpc_bench_" + std::to_string(::getpid()) + ".lpv");
    dieselmpc::hierarchicalmpc::write_lpv_table_file(
        p.string(), dieselmpc::hierarchicalmpc::reference::plant_linearised_table(
                        {1100, 1300, 1500, 1700, 1850}, {75, 100, 125, 150, 175, 200},
                        DMPC_TEST_RESOURCES_DIR "/calibration/baseline_calibration.csv",
                        DMPC_TEST_RESOURCES_DIR "/dieselairpath/engine_parameters.txt"));
    return p.string();
  }();
  return f;
}

// Manual time = the controller's doStep only; each iteration is one 0.01 s communication step.
void BM_MpcDoStepInClosedLoop(benchmark::State& state) {
  Loop loop(table_file(), state.range(0) != 0);
  for (int k = 0; k < 100; ++k) loop.step();  // past the initial transient
  for (auto _ : state) state.SetIterationTime(loop.step());
  state.SetLabel(state.range(0) ? "EMPC-B" : "baseline");
}
BENCHMARK(BM_MpcDoStepInClosedLoop)->Arg(0)->Arg(1)->UseManualTime()->Iterations(2000)->Repetitions(3)
    ->ComputeStatistics("max", [](const std::vector<double>& v) { return *std::max_element(v.begin(), v.end()); });

// Distribution over 60 s (6000 communication steps): median, p99 and max of the doStep wall time, for every
// step and for the steps that sample the EMPC (every 10th: EMPC + airpath MPC).
void BM_MpcDoStepDistribution(benchmark::State& state) {
  for (auto _ : state) {
    Loop loop(table_file(), state.range(0) != 0);
    std::vector<double> all, empc;
    for (int k = 0; k < 6000; ++k) {
      const double dt = loop.step();
      all.push_back(dt);
      if (k % 10 == 0) empc.push_back(dt);
    }
    auto pct = [](std::vector<double> v, double q) {
      std::sort(v.begin(), v.end());
      return v[std::min(v.size() - 1, static_cast<std::size_t>(q * (v.size() - 1) + 0.5))];
    };
    state.counters["all_median_us"] = 1e6 * pct(all, 0.5);
    state.counters["all_p99_us"] = 1e6 * pct(all, 0.99);
    state.counters["all_max_us"] = 1e6 * pct(all, 1.0);
    state.counters["empc_step_median_us"] = 1e6 * pct(empc, 0.5);
    state.counters["empc_step_p99_us"] = 1e6 * pct(empc, 0.99);
    state.counters["empc_step_max_us"] = 1e6 * pct(empc, 1.0);
  }
  state.SetLabel(state.range(0) ? "EMPC-B" : "baseline");
}
BENCHMARK(BM_MpcDoStepDistribution)->Arg(0)->Arg(1)->Iterations(1)->Unit(benchmark::kMillisecond);

// The whole closed-loop step (both FMUs and the exchange).
void BM_ClosedLoopStep(benchmark::State& state) {
  Loop loop(table_file(), true);
  for (int k = 0; k < 100; ++k) loop.step();
  for (auto _ : state) loop.step();
}
BENCHMARK(BM_ClosedLoopStep)->Iterations(2000);
}  // namespace

BENCHMARK_MAIN();
