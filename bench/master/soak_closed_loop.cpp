// Soak check (issue 18): the same system run several times in ONE process, each run recorded to its
// own CSV; prints the resident set after each run and whether every run's results are bit-identical
// to the first (columns that measure the host's wall clock, named *solve_time*, excepted). Run it
// twice (two processes) and compare the CSVs across them too; docs/security.md has the figures.
//   soak_closed_loop SYSTEM.ssd FMU_DIR INPUT.csv STOP_S OUT_DIR RUNS [--isolate]
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

#include "dieselmpc/algorithm/execution.hpp"
#include "dieselmpc/algorithm/exogenous.hpp"
#include "dieselmpc/system/fmu_dir.hpp"
#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/observers/csv_recorder.hpp"
#include "dieselmpc/system/system.hpp"

namespace fs = std::filesystem;
using namespace dieselmpc::master;

namespace {

long status_kb(const char* key) {
  std::ifstream in("/proc/self/status");
  std::string k;
  long v = -1;
  std::string line;
  while (std::getline(in, line))
    if (line.rfind(key, 0) == 0) return std::atol(line.c_str() + std::strlen(key));
  return v;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 7) {
    std::fprintf(stderr, "usage: %s SYSTEM.ssd FMU_DIR INPUT.csv STOP_S OUT_DIR RUNS [--isolate]\n", argv[0]);
    return 2;
  }
  const fs::path ssd = argv[1], fmu_dir = argv[2], input = argv[3], out = argv[5];
  const double stop = std::atof(argv[4]);
  const int runs = std::atoi(argv[6]);
  LoadOptions load;
  load.isolated = argc > 7 && std::string(argv[7]) == "--isolate";
  fs::create_directories(out);
  for (int r = 0; r < runs; ++r) {
    const fs::path csv = out / ("run" + std::to_string(r) + ".csv");
    {
      SystemSpec spec = parse_ssd(ssd);
      dieselmpc::master::resolve_fmu_sources(spec, fmu_dir);
      System sys = build_system(std::move(spec), {}, load, false);
      ExecutionOptions o;
      o.stop = stop;
      Execution exe(sys, o);
      exe.set_inputs(load_input_csv(input, Interpolation::Linear, ""));
      auto rec = record_csv(exe, csv, {}, 1);
      auto s = exe.run();
      std::printf("run %d: %llu steps, %.1f s wall\n", r, static_cast<unsigned long long>(s.steps), s.wall_seconds);
    }  // system, FMUs and instances gone: what is still resident now is what a run leaves behind
    std::printf("run %d: VmRSS %ld kB, VmHWM %ld kB\n", r, status_kb("VmRSS:"), status_kb("VmHWM:"));
    std::fflush(stdout);
  }
  // Compared after all runs, so that reading the results does not count in the figures above.
  bool identical = true;
  const auto first = dieselmpc::csv::read_csv(out / "run0.csv");
  for (int r = 1; r < runs; ++r) {
    const auto t = dieselmpc::csv::read_csv(out / ("run" + std::to_string(r) + ".csv"));
    for (std::size_t c = 0; c < t.cols(); ++c) {
      if (t.names[c].find("solve_time") != std::string::npos) continue;
      if (c >= first.cols() || t.names[c] != first.names[c] || t.data[c] != first.data[c]) {
        identical = false;
        std::printf("run %d: column %s differs from run 0\n", r, t.names[c].c_str());
      }
    }
  }
  std::printf("%s\n", identical ? "all runs bit-identical (solve-time columns excepted)" : "RUNS DIFFER");
  return identical ? 0 : 1;
}
