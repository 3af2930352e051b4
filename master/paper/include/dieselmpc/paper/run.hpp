// One run of the study: a scenario under one tuning, in-process on the plan's shared System (each run
// has its own FMU instances, so runs go in parallel threads). The time series goes to a CSV as it is
// computed; a run that fails keeps its rows and says where and why it failed.
#pragma once

#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "dieselmpc/algorithm/observer.hpp"
#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/paper/plan.hpp"
#include "dieselmpc/paper/tables.hpp"
#include "dieselmpc/paper/targets.hpp"

namespace dieselmpc::paper {

struct ComponentTime {
  std::string component;
  double do_step_s = 0;      // wall time of the component's part of the steps (inputs set, fmi2DoStep, outputs read)
  double do_step_cpu_s = 0;  // thread CPU time of the same
};

struct RunOutcome {
  study::Scenario scenario;
  study::Tuning tuning;
  std::filesystem::path csv;   // the time series (kept also when the run failed)
  std::size_t rows = 0;
  bool ok = false;
  std::string error;           // what failed, where (component, time) — empty when ok
  std::vector<std::string> fmu_log;  // the FMUs' warnings and errors, each message once (at most 20)
  master::RunSummary summary;  // steps, simulated and wall time, real-time factor
  std::vector<ComponentTime> components;
  double evaluation_s = 0;     // after the run: KPIs and the airpath figure from the recorded rows
  double warmup_s = 0;
  double soot_max_pct = 0;     // the controller's soot limit in this run (violation time)
  std::optional<study::RunResult> result;  // the KPIs, when the run finished and they could be computed
  std::optional<csv::Table> series;        // the columns the comparison figures need, when ok
};

// "WHTC EMPC-B": the run as the tables name it.
std::string display_name(const RunOutcome& r);

// Progress: called from the run's thread with one line of text (no newline).
using ProgressSink = std::function<void(const std::string&)>;

// Runs, records, computes the KPIs, and (plan.options.figures) draws the run's airpath figure. Never
// throws for a failure of the run itself: it is reported in the outcome.
RunOutcome run_one(const StudyPlan& plan, study::Scenario scenario, study::Tuning tuning, const ProgressSink& progress);

// The same run with its parameters given explicitly (the sweep, master/sweep): `parameters` are
// dotted names ("mpc.alpha", "plant.x") with their values as text, set in order after the system's
// bindings; the time series goes to `csv` (none when empty: the KPIs are computed from the rows kept in
// memory either way); `tuning` only labels the result. No airpath figure when `airpath_figure` is empty.
struct RunSetup {
  std::string label;  // progress lines
  std::vector<std::pair<std::string, std::string>> parameters;
  std::filesystem::path csv;
  std::filesystem::path airpath_figure;
};
RunOutcome run_one(const StudyPlan& plan, study::Scenario scenario, study::Tuning tuning, const RunSetup& setup,
                   const ProgressSink& progress);

// The KPIs of a recorded run (window after the warm-up), from the rows run_one keeps (master::SeriesRecorder) or a
// CSV read back; throws (naming file and column) when a column is missing or a series is unusable.
study::RunResult run_kpis(const StudyPlan& plan, study::Scenario scenario, study::Tuning tuning, const csv::Table& series,
                          double warmup_s, double soot_max_pct);

// Where a run's files go under the output folder.
std::filesystem::path series_file(const StudyOptions& o, study::Scenario s, study::Tuning t);     // runs/<s>_<t>.csv
std::filesystem::path airpath_figure_file(const StudyOptions& o, study::Scenario s, study::Tuning t);  // figures/airpath_<s>_<t>.png
// figures/target_<label>_<s>_<t>.png: the time series around a target check that is not met (targets.hpp's label,
// non-alphanumerics as '_').
std::filesystem::path target_figure_file(const StudyOptions& o, study::Target target, study::Scenario s, study::Tuning t);

}  // namespace dieselmpc::paper
