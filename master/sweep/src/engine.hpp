// The sweep's engines. Both write one result file per run into the sweep folder (results.hpp):
//  * in process (`--engine threads`): the pending runs, `jobs` at a time in threads, each through
//    paper::run_one, the path `dieselmpc paper` uses;
//  * SLURM (`--engine slurm`, slurm.hpp): a job array whose tasks run `dieselmpc sweep task`, which is
//    the in-process engine on the task's share of the runs.
#pragma once

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "dieselmpc/sweep/results.hpp"
#include "dieselmpc/sweep/sweep.hpp"

namespace dieselmpc::sweep {

struct EngineReport {
  std::size_t ok = 0, failed = 0;
  double wall_s = 0;
  std::vector<std::string> failures;  // "id: error"
};

// The ids of the runs that are not done (missing, failed, or with a result that does not check), in
// manifest order. `skipped_why` gets one line per result file that is there but does not count.
std::vector<std::string> pending_runs(const Sweep& sweep, const std::filesystem::path& dir,
                                      std::vector<std::string>* skipped_why = nullptr);

// Runs `ids` in process, `jobs` at a time (0: the machine's cores). A failed run is reported (its result
// file says why) and does not stop the others. `engine` is recorded in each result ("threads",
// "slurm:<job>_<task>").
EngineReport run_in_process(const Sweep& sweep, const std::filesystem::path& dir, const std::vector<std::string>& ids,
                            unsigned jobs, const std::string& engine, std::FILE* progress);

}  // namespace dieselmpc::sweep
