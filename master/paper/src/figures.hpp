// The study's comparison figures, as the paper draws them (Sec. 4): NOx and soot over time, the baseline
// against EMPC tunings, by the NN and by the physics model (second opinion); and the index entries of every
// run's airpath figure (drawn by run_one).
#pragma once

#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "dieselmpc/paper/plan.hpp"
#include "dieselmpc/paper/targets.hpp"
#include "dieselmpc/paper/study_runner.hpp"

namespace dieselmpc::paper {

struct FigureEntry {
  std::filesystem::path file;
  std::string what;  // for the report's index: what it shows, which paper figure it is like
};

// Draws the comparison figures the runs allow into <out>/figures; a figure that cannot be drawn goes to
// `problems`. Returns every figure of the study (the comparisons and the runs' airpath figures).
std::vector<FigureEntry> write_figures(const StudyPlan& plan, const StudyRun& study, std::vector<std::string>& problems);

// For every issue-12 target check that is not met and names an event (a peak: PeakSootLowered, NoPeakPinned,
// TipInNnVsPhysics), the time series around it (event_figure: the run and, for a change against the baseline, the
// baseline; NN and physics model): figures/target_<target>_<scenario>_<tuning>.png. Returns them for the index.
std::vector<FigureEntry> write_target_figures(const StudyPlan& plan, const StudyRun& study,
                                              std::span<const study::TargetCheck> checks, std::vector<std::string>& problems);

}  // namespace dieselmpc::paper
