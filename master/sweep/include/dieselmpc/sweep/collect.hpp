// `dieselmpc sweep collect DIR`: every run's result (checked) in one CSV, the Pareto-optimal tunings
// of the spec's two objectives (both minimised; default cumulative NOx against average soot) among the
// tunings that meet the spec's constraint, and the front drawn with the paper's tunings marked.
//
// Tunings are compared per scenario, each objective averaged over the repeat seeds. The constraint
// (e.g. `constraint = torque_deficit_rms_Nm <= 25`) applies when the results carry that KPI; when this
// build's KPI module does not compute it, the front is unconstrained and the report says so.
//
// Writes into DIR: sweep.csv (one row per run of the manifest: id, scenario, tuning, seed, point, every
// swept parameter as set, status, every KPI; "nan" where a run has no value), timings.csv (wall and
// CPU time, host and engine per run), pareto.csv (one row per tuning and scenario: the objectives, the
// constraint KPI, feasible, on the front), pareto.md, front_<scenario>.png and .svg.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "dieselmpc/sweep/results.hpp"

namespace dieselmpc::sweep {

struct Collected {
  std::vector<RunStatus> runs;
  std::size_t done = 0, failed = 0, missing = 0, invalid = 0;
  std::vector<std::filesystem::path> files;  // written
  std::string report_markdown;               // pareto.md: the fronts, the references, what is missing
  std::vector<std::string> notes;            // e.g. the constraint could not be applied
};

Collected collect(const std::filesystem::path& dir, bool figures = true);

}  // namespace dieselmpc::sweep
