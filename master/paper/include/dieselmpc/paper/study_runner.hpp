// Runs every (scenario, tuning) of a plan, `jobs` at a time in threads, with a progress line when a run
// starts, at each quarter and when it ends. One run failing does not stop the others.
#pragma once

#include <cstdio>
#include <vector>

#include "dieselmpc/paper/plan.hpp"
#include "dieselmpc/paper/run.hpp"

namespace dieselmpc::paper {

struct StudyRun {
  std::vector<RunOutcome> runs;  // in the plan's order: scenario, then tuning
  double wall_s = 0;             // the whole study, wall clock
  double cpu_s = 0;              // the whole study, CPU time of the process (all threads)
  double load_start = -1, load_end = -1;  // 1-minute load average before and after (-1: not available)
  unsigned jobs = 1;
  const RunOutcome* find(study::Scenario s, study::Tuning t) const;  // nullptr: not in the study
};

// Progress lines go to `progress` (nullptr: silent).
StudyRun run_study(const StudyPlan& plan, std::FILE* progress);

}  // namespace dieselmpc::paper
