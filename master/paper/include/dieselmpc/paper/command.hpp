// `dieselmpc paper`: the paper's Sec. 4 study — scenarios x tunings in parallel, Tables 2-5 against the
// paper's reported changes, the figures, time series, per-run KPIs and the run summary. docs/study.md.
#pragma once

#include <string>

#include "dieselmpc/paper/plan.hpp"

namespace dieselmpc::paper {

// The shipped closed loop, tunings and calibration; the build's FMUs.
StudyOptions default_study_options();
std::string default_fmu_dir();

struct PaperOptions {
  StudyOptions study = default_study_options();  // its fmu_dir is set from fmu_dir below
  std::string fmu_dir = default_fmu_dir();       // FMU sources looked up here first; "none" or empty: next to the .ssd
  bool quiet = false;                            // no progress lines
};

// Exit status 0 when every run and output was produced, 1 otherwise; refused options are thrown as UsageError.
int run(const PaperOptions& options);

}  // namespace dieselmpc::paper
