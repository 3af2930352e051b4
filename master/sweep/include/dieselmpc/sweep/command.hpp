// `dieselmpc sweep`: run a sweep (what is not done yet) on threads or a SLURM array, `sweep collect` its
// results (sweep.csv, Pareto front, figure), `sweep task` one SLURM array task. docs/sweep.md.
#pragma once

#include <string>
#include <vector>

#include "dieselmpc/sweep/slurm.hpp"

namespace dieselmpc::sweep {

// The build's FMUs and the shipped calibration.
std::string default_fmu_dir();
std::string default_calibration_dir();

struct SweepOptions {
  std::string spec_file;
  std::string out;                    // empty: out/sweep/<spec name>
  std::string engine = "threads";     // or slurm
  unsigned long long jobs = 0;        // threads engine; 0: the machine's cores
  std::string fmu_dir = default_fmu_dir();  // "none" or empty: next to the system file
  std::string calibration_dir = default_calibration_dir();
  SlurmOptions slurm;
  bool dry_run = false, quiet = false;
};
int run(const SweepOptions& options);  // 0 when every run is done, 1 otherwise

struct CollectOptions {
  std::string dir;
  bool figures = true;
};
int collect(const CollectOptions& options);  // 0 when every run is done, 1 otherwise

struct TaskOptions {
  std::string dir, batch;
  unsigned long long index = 0, runs_per_task = 1, jobs = 1;
  bool index_given = false;
};
int task(const TaskOptions& options);  // 0 when every run of the task succeeded, 1 otherwise

}  // namespace dieselmpc::sweep
