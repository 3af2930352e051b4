// dieselmpc paper: the paper's Sec. 4 study — scenarios x tunings in parallel, Tables 2-5 against the
// paper's reported changes, the figures, time series, per-run KPIs and the run summary. docs/study.md.
#include <cstdio>
#include <string>

#include "cli/subcommands.hpp"
#include "dieselmpc/datadir/datadir.hpp"
#include "paper/outputs.hpp"
#include "paper/plan.hpp"
#include "paper/study_runner.hpp"


namespace dieselmpc::cli {

namespace {

const char* kUsage = R"(usage: dieselmpc paper [options]

The study of the paper's Sec. 4: the step/ramp case, the WHTC and the FTP, each for the baseline (w/o EMPC)
and EMPC-A..D, in parallel; the paper's Tables 2-5 (our % changes against the baseline, the paper's, and
whether the directions agree) as Markdown and CSV, figures like the paper's (PNG), the time series of
every run, per-run KPIs (soot-limit time, airpath tracking error, the physics model's second opinion) and
a run summary (wall time, real-time factor, doStep time per component). KPIs skip the warm-up (30 s
step/ramp, 100 s cycles). A failed run is reported and keeps its rows; the others' results are written.
Exit status 0 when every run and output was produced, 1 otherwise, 2 for a command-line mistake.

  --out DIR           output folder (default: out)
  --scenarios LIST    of step_ramp, whtc, ftp (default: all three)
  --tunings LIST      of baseline, empc_a, empc_b, empc_c, empc_d (default: all five)
  --jobs N            runs in parallel (default: the machine's cores)
  --duration S        shortened study: S seconds of each scenario after its warm-up
  --system FILE.ssd   the closed loop (default: resources/systems/closed_loop.ssd)
  --fmu-dir DIR       FMU sources looked up here first, then next to the .ssd (default: the build's fmus/;
                      'none': next to the .ssd only)
  --tuning-dir DIR    <tuning>.ssv files (default: resources/hierarchicalmpc)
  --controller NAME   the component the tuning is bound to (default: mpc); also --plant NAME (plant),
                      --emissions NAME (nn), --physics NAME (physics; optional in the system)
  --calibration DIR   full-load curve and torque<->fuel map for the cycles (default: resources/calibration)
  --every N           time-series CSV: one communication point in N (default 1; KPIs use the CSV)
  --no-figures        tables and time series only
  --quiet             no progress lines
)";

}  // namespace

int paper_main(int argc, char** argv) {
  Args a(argc, argv, "paper");
  paper::StudyOptions o;
  o.system_file = (datadir::resources_dir() / "systems/closed_loop.ssd").string();
  o.tuning_dir = (datadir::resources_dir() / "hierarchicalmpc").string();
  o.calibration_dir = (datadir::resources_dir() / "calibration").string();
  std::string fmu_dir = datadir::fmu_dir().string(), s;
  bool quiet = false;
  while (!a.done()) {
    double d;
    unsigned long long u;
    if (a.flag("--help") || a.flag("-h")) {
      std::fputs(kUsage, stdout);
      return 0;
    }
    try {
      if (a.option("--out", s)) o.out_dir = s;
      else if (a.option("--scenarios", s)) o.scenarios = paper::parse_scenarios(s);
      else if (a.option("--tunings", s)) o.tunings = paper::parse_tunings(s);
      else if (a.option("--jobs", u)) o.jobs = static_cast<unsigned>(u);
      else if (a.option("--duration", d)) o.duration_s = d;
      else if (a.option("--system", s)) o.system_file = s;
      else if (a.option("--fmu-dir", fmu_dir)) {}
      else if (a.option("--tuning-dir", s)) o.tuning_dir = s;
      else if (a.option("--controller", o.names.controller)) {}
      else if (a.option("--plant", o.names.plant)) {}
      else if (a.option("--emissions", o.names.emissions)) {}
      else if (a.option("--physics", o.names.physics)) {}
      else if (a.option("--calibration", s)) o.calibration_dir = s;
      else if (a.option("--every", u)) o.record_every = u;
      else if (a.flag("--no-figures")) o.figures = false;
      else if (a.flag("--quiet") || a.flag("-q")) quiet = true;
      else a.unknown();
    } catch (const paper::PaperError& e) {
      throw UsageError(e.what());
    }
  }
  if (o.duration_s && !(*o.duration_s > 0)) throw UsageError("--duration must be positive");
  if (o.record_every == 0) throw UsageError("--every must be at least 1");
  if (fmu_dir != "none" && !fmu_dir.empty()) o.fmu_dir = fmu_dir;

  const paper::StudyPlan plan = paper::make_plan(o);
  for (const auto& w : plan.system->warnings()) std::fprintf(stderr, "warning: %s\n", w.c_str());
  paper::write_inputs(plan);
  if (!quiet)
    std::fprintf(stderr, "dieselmpc paper: %zu scenarios x %zu tunings on %s into %s\n", plan.scenarios.size(),
                 plan.tunings.size(), o.system_file.string().c_str(), o.out_dir.string().c_str());
  const paper::StudyRun st = paper::run_study(plan, quiet ? nullptr : stderr);
  const paper::Outputs out = paper::write_outputs(plan, st);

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

}  // namespace dieselmpc::cli
