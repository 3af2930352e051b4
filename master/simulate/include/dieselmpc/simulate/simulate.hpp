// `dieselmpc simulate`: run a system (.ssd) or a single FMU with fixed communication steps; results to CSV
// (flushed as it goes, so a failed run keeps its rows), optional KPIs of chosen signals on stdout.
#pragma once

#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "dieselmpc/algorithm/execution.hpp"
#include "dieselmpc/system/system.hpp"

namespace dieselmpc::simulate {

struct SimulateOptions {
  std::string target;                   // SYSTEM.ssd or MODEL.fmu
  master::ExecutionOptions execution;   // start, stop, step, tolerance, retry, FMU logging
  master::LoadOptions load;             // strict, isolated, call timeout
  std::string algorithm = "gauss-seidel";  // or gs, jacobi
  std::string interpolation = "linear";    // or hold, zoh (of --input)
  std::string time_column;              // of --input; empty: the first column
  std::vector<std::string> inputs;      // exogenous-input CSV files
  std::vector<std::string> params;      // C.V=VALUE before initialization
  // A system file's FMU sources are looked up here first, then next to the .ssd. Unset: the build's (or the
  // installation's) fmus/ folder when it exists, as paper, sweep and dyno do; "none": next to the .ssd only.
  // Refused for a single .fmu.
  std::optional<std::string> fmu_dir;
  std::string output;                   // empty: <system name>_results.csv
  std::string record;                   // A,B,...; empty: the default columns
  unsigned long long every = 1;         // record one communication point in N
  std::string kpis;                     // A,B,...: KPIs printed at the end
  double kpi_from = -std::numeric_limits<double>::infinity();
  bool break_loops = false;
  bool quiet = false;
};

// Exit status 0, or 1 when the run failed (the rows so far kept); refused options are thrown as UsageError.
int run(const SimulateOptions& options);

}  // namespace dieselmpc::simulate
