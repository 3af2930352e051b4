// What the study writes, from the runs that finished (a failed run is listed with its error and the rows
// it kept; the others' results are written all the same):
//   inputs/<scenario>_inputs.csv     the exogenous inputs (also usable with `dieselmpc simulate --input`)
//   runs/<scenario>_<tuning>.csv     the full time series of each run
//   tables.md, table2..5.csv         the paper's Tables 2-5 (ours, the paper's, agreement), runs.csv
//                                    (per-run KPIs, soot-limit time, tracking error), physics.csv, targets.csv
//                                    (issue 12 item 5 targets, also in tables.md)
//   figures/*.png                    like the paper's Figs: NOx and soot baseline vs EMPC (NN, and the
//                                    physics model's second opinion), airpath per run
//   summary.md, summary.csv          per run: status, wall time, real-time factor, doStep time per component
//   report.md                        all of it in one page, with the figure index and the resources the FMUs
//                                    carry against the source tree's (fmu_resources.hpp)
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "dieselmpc/paper/plan.hpp"
#include "dieselmpc/paper/study_runner.hpp"

namespace dieselmpc::paper {

// inputs/<scenario>_inputs.csv for every scenario of the plan; returns the files.
std::vector<std::filesystem::path> write_inputs(const StudyPlan& plan);

struct Outputs {
  std::vector<std::filesystem::path> files;  // everything written (beside the inputs and time series)
  std::vector<std::string> problems;         // results that could not be produced, and why
  std::vector<std::string> notes;            // not produced because not asked for (e.g. no baseline run)
  std::string tables_markdown;               // Tables 2-5 and the per-run tables, to print
  std::string summary_markdown;              // the run summary, to print
};

// Never throws for a missing run or figure: that goes to `problems`. Throws only when it cannot write.
Outputs write_outputs(const StudyPlan& plan, const StudyRun& study);

}  // namespace dieselmpc::paper
