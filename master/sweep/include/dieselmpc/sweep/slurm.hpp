// The SLURM engine: the pending runs of a sweep as one job array (`sbatch --array=0-M%N`), each task
// running `dieselmpc sweep task` (the in-process engine) on its share of the runs and writing one
// result file per run into the sweep folder, which must be on a file system every node sees. SLURM
// schedules; a retry is a resubmission (`dieselmpc sweep SPEC --engine slurm` again submits only what
// is not done). Nothing of ours runs between the tasks: no scheduler, no daemon.
#pragma once

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "dieselmpc/sweep/sweep.hpp"

namespace dieselmpc::sweep {

struct SlurmOptions {
  unsigned throttle = 0;            // at most this many tasks at once (the array's %N); 0: no limit
  unsigned cpus_per_task = 1;       // --cpus-per-task; the task runs that many runs at a time
  std::size_t runs_per_task = 1;    // runs per array task, done one after the other (or cpus_per_task at a time)
  std::string time_limit;           // --time, e.g. 00:20:00; empty: the partition's default
  std::string partition;            // --partition; empty: the default partition
  std::vector<std::string> sbatch_args;  // more sbatch options, passed as given
  bool wait = true;                 // return when every task has ended (asks squeue)
};

struct Submission {
  std::string job_id;
  std::size_t tasks = 0;
  std::filesystem::path batch;   // the run ids of this submission, one per line
};

// Writes DIR/slurm/batch-<n>.ids and DIR/slurm/task.sh and submits them. Refuses (SweepError) while an
// earlier submission from DIR is still queued or running, so two submissions never run the same run.
Submission submit_slurm(const Sweep& sweep, const std::filesystem::path& dir, const std::vector<std::string>& ids,
                        const SlurmOptions& options, std::FILE* progress);

// The runs of array task `index` of a batch file: ids [index * runs_per_task, (index + 1) * runs_per_task).
std::vector<std::string> task_share(const std::filesystem::path& batch, std::size_t index, std::size_t runs_per_task);

struct CommandResult {
  int status = -1;  // exit status; 128 + signal when killed; -1 when it could not start
  std::string out;  // standard output
};
// Runs a program (looked up in PATH) with arguments, standard output captured, standard error passed through.
CommandResult run_command(const std::vector<std::string>& argv);

}  // namespace dieselmpc::sweep
