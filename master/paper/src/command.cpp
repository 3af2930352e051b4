// dieselmpc paper (paper/command.hpp).
#include "dieselmpc/paper/command.hpp"

#include <cstdio>
#include <string>

#include "dieselmpc/common/usage_error.hpp"
#include "dieselmpc/datadir/datadir.hpp"
#include "dieselmpc/paper/outputs.hpp"
#include "dieselmpc/paper/plan.hpp"
#include "dieselmpc/paper/study_runner.hpp"


namespace dieselmpc::paper {

StudyOptions default_study_options() {
  StudyOptions o;
  o.system_file = (datadir::resources_dir() / "systems/closed_loop.ssd").string();
  o.tuning_dir = (datadir::resources_dir() / "hierarchicalmpc").string();
  o.calibration_dir = (datadir::resources_dir() / "calibration").string();
  o.resources_dir = datadir::resources_dir();
  return o;
}

std::string default_fmu_dir() { return datadir::fmu_dir().string(); }

int run(const PaperOptions& options) {
  StudyOptions o = options.study;
  const std::string& fmu_dir = options.fmu_dir;
  const bool quiet = options.quiet;
  if (o.duration_s && !(*o.duration_s > 0)) throw UsageError("--duration must be positive");
  if (o.record_every == 0) throw UsageError("--every must be at least 1");
  if (fmu_dir != "none" && !fmu_dir.empty()) o.fmu_dir = fmu_dir;

  const StudyPlan plan = make_plan(o);
  for (const auto& w : plan.system->warnings()) std::fprintf(stderr, "warning: %s\n", w.c_str());
  // Before the runs, so that a study on a stale FMU can be stopped (also in report.md, "FMU resources").
  for (const auto& n : stale_resource_notes(plan.fmu_resources)) std::fprintf(stderr, "dieselmpc paper: note: %s\n", n.c_str());
  write_inputs(plan);
  if (!quiet)
    std::fprintf(stderr, "dieselmpc paper: %zu scenarios x %zu tunings on %s into %s\n", plan.scenarios.size(),
                 plan.tunings.size(), o.system_file.string().c_str(), o.out_dir.string().c_str());
  const StudyRun st = run_study(plan, quiet ? nullptr : stderr);
  const Outputs out = write_outputs(plan, st);

  std::fputs(out.tables_markdown.c_str(), stdout);
  std::fputs("\n", stdout);
  std::fputs(out.summary_markdown.c_str(), stdout);
  std::fflush(stdout);  // before the closing lines on stderr, so a terminal shows them in order
  for (const auto& p : out.notes) std::fprintf(stderr, "dieselmpc paper: note: %s\n", p.c_str());
  for (const auto& p : out.problems) std::fprintf(stderr, "dieselmpc paper: %s\n", p.c_str());
  std::size_t failed = 0;
  for (const auto& r : st.runs) failed += r.ok ? 0 : 1;
  std::fprintf(stderr, "dieselmpc paper: %zu of %zu runs ok in %.1f s wall; report: %s\n", st.runs.size() - failed,
               st.runs.size(), st.wall_s, (o.out_dir / "report.md").string().c_str());
  return failed == 0 && out.problems.empty() ? 0 : 1;
}

}  // namespace dieselmpc::paper
