// `identify` over the full calibration grid (the default settings of the command), wall time with 1 and 2
// worker threads. Counters: points, failed, summed per-point wall time (the work), and CPU of the process.
#include <benchmark/benchmark.h>
#include "dieselmpc/test_paths.hpp"

#include <ctime>

#include "dieselmpc/identify/grid_identify.hpp"
#include "dieselmpc/identify/command.hpp"

using namespace dieselmpc::identify;

static void BM_IdentifyGrid(benchmark::State& state) {
  GridConfig cfg;
  cfg.system.plant_fmu = std::string(DMPC_TEST_FMU_DIR) + "/DieselAirpath.fmu";
  cfg.system.emissions_fmu = std::string(DMPC_TEST_FMU_DIR) + "/EmissionsNN.fmu";  // the default, as the paper
  cfg.baseline = load_baseline(std::string(DMPC_TEST_RESOURCES_DIR) + "/calibration", {}, {}, false);
  cfg.threads = static_cast<int>(state.range(0));
  cfg.command = "bench_identify";
  double work = 0, failed = 0, points = 0;
  for (auto _ : state) {
    const GridResult r = identify_grid(cfg);
    for (const auto& p : r.points) work += p.wall_s;
    failed += r.failed();
    points += static_cast<double>(r.points.size());
  }
  state.counters["points"] = points / static_cast<double>(state.iterations());
  state.counters["failed"] = failed / static_cast<double>(state.iterations());
  state.counters["sum_point_wall_s"] = work / static_cast<double>(state.iterations());
}
BENCHMARK(BM_IdentifyGrid)->Arg(1)->Arg(2)->Iterations(1)->UseRealTime()->MeasureProcessCPUTime()->Unit(benchmark::kSecond);

BENCHMARK_MAIN();
