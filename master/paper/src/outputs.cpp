#include "dieselmpc/paper/outputs.hpp"

#include "figures.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <optional>
#include <sstream>

#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/paper/tables.hpp"
#include "dieselmpc/paper/targets.hpp"

namespace fs = std::filesystem;

namespace dieselmpc::paper {

namespace {

using study::Scenario;
using study::Tuning;

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

void write_text(const fs::path& file, const std::string& text) {
  std::ofstream f(file, std::ios::binary);
  f << text;
  if (!f) throw PaperError(file.string() + ": cannot write");
}

std::string read_text(const fs::path& file) {
  std::ifstream f(file, std::ios::binary);
  std::ostringstream os;
  os << f.rdbuf();
  return os.str();
}

// Per-run status, timing and where the time went.
std::string summary_markdown(const StudyPlan& plan, const StudyRun& st) {
  std::ostringstream os;
  const auto& comps = plan.system->components();
  os << "| scenario | MPC | status | simulated [s] | wall [s] | CPU [s] | real-time factor | steps |";
  for (const auto& c : comps) os << " " << c.name << " doStep wall / CPU [s] |";
  os << " master + recording wall / CPU [s] | evaluation [s] |\n| --- | --- | --- |" << std::string(" ---: |") + " ---: | ---: | ---: | ---: |";
  for (std::size_t i = 0; i < comps.size(); ++i) os << " ---: |";
  os << " ---: | ---: |\n";
  double sum_wall = 0, sum_cpu = 0;
  for (const auto& r : st.runs) {
    sum_wall += r.summary.wall_seconds;
    sum_cpu += r.summary.cpu_seconds;
    os << "| " << study::name(r.scenario) << " | " << study::name(r.tuning) << " | " << (r.ok ? "ok" : "**failed**") << " | "
       << fmt("%.1f", r.summary.end_time - r.summary.start_time) << " | " << fmt("%.2f", r.summary.wall_seconds) << " | "
       << fmt("%.2f", r.summary.cpu_seconds) << " | " << (r.ok ? fmt("%.0f", r.summary.real_time_factor) : "-") << " | "
       << r.summary.steps << " |";
    double in_fmus = 0, in_fmus_cpu = 0;
    for (std::size_t i = 0; i < comps.size(); ++i) {
      if (i < r.components.size()) {
        os << " " << fmt("%.2f", r.components[i].do_step_s) << " / " << fmt("%.2f", r.components[i].do_step_cpu_s) << " |";
        in_fmus += r.components[i].do_step_s;
        in_fmus_cpu += r.components[i].do_step_cpu_s;
      } else {
        os << " - |";
      }
    }
    os << " "
       << (r.components.empty() ? "-"
                                : fmt("%.2f", r.summary.wall_seconds - in_fmus) + " / " +
                                      fmt("%.2f", r.summary.cpu_seconds - in_fmus_cpu))
       << " | " << fmt("%.2f", r.evaluation_s) << " |\n";
  }
  os << "\nWhole study: " << fmt("%.1f", st.wall_s) << " s wall, " << fmt("%.1f", st.cpu_s) << " s CPU, " << st.runs.size()
     << " runs, " << st.jobs << " at a time (sum of the runs' wall times " << fmt("%.1f", sum_wall) << " s, of their thread CPU times "
     << fmt("%.1f", sum_cpu) << " s); load average " << fmt("%.2f", st.load_start) << " before, " << fmt("%.2f", st.load_end)
     << " after. CPU = the run thread's CPU clock; wall counts other processes' time on a "
        "shared machine. Evaluation = KPIs and the airpath figure from the recorded rows, after the run.\n";
  bool any_failed = false;
  for (const auto& r : st.runs)
    if (!r.ok) {
      if (!any_failed) os << "\n**Failed runs** (their rows up to the failure are kept in runs/):\n\n";
      any_failed = true;
      os << "- " << display_name(r) << " (" << r.rows << " rows in " << r.csv.filename().string() << "): " << r.error << "\n";
    }
  return os.str();
}

void write_summary_csv(const fs::path& file, const StudyPlan& plan, const StudyRun& st) {
  std::vector<std::string> names{"scenario", "tuning", "ok", "simulated", "wall", "real_time_factor", "steps", "rows"},
      units{"code", "code", "1/0", "s", "s", "1", "1", "1"};
  for (const auto& c : plan.system->components()) {
    names.push_back("do_step_" + c.name);
    units.push_back("s");
  }
  names.insert(names.end(), {"master_and_recording", "evaluation", "cpu"});
  units.insert(units.end(), {"s", "s", "s"});
  for (const auto& c : plan.system->components()) {
    names.push_back("do_step_cpu_" + c.name);
    units.push_back("s");
  }
  names.insert(names.end(), {"master_and_recording_cpu", "load_average"});
  units.insert(units.end(), {"s", "1"});
  auto comments = study::csv_legend();
  comments.insert(comments.begin(), "dieselmpc paper: per-run status and wall time; do_step_<component> = wall time of the "
                                    "component's part of the steps (its inputs set, fmi2DoStep, its outputs read), master_and_recording = the rest (data exchange, CSV, observers); evaluation = "
                                    "after the run (CSV read back, KPIs, airpath figure); cpu = the run thread's CPU time, "
                                    "do_step_cpu_<component> the component's part, "
                                    "master_and_recording_cpu the rest; load_average = 1-minute load average at the end of the study");
  csv::Writer w(file, names, units, comments);
  w.set_flush_interval(0);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (const auto& r : st.runs) {
    std::vector<double> row{double(study::code(r.scenario)), double(study::code(r.tuning)), r.ok ? 1.0 : 0.0,
                            r.summary.end_time - r.summary.start_time, r.summary.wall_seconds,
                            r.ok ? r.summary.real_time_factor : nan, double(r.summary.steps), double(r.rows)};
    double in_fmus = 0;
    for (std::size_t i = 0; i < plan.system->components().size(); ++i) {
      const double v = i < r.components.size() ? r.components[i].do_step_s : nan;
      row.push_back(v);
      if (std::isfinite(v)) in_fmus += v;
    }
    row.push_back(r.components.empty() ? nan : r.summary.wall_seconds - in_fmus);
    row.push_back(r.evaluation_s);
    row.push_back(r.summary.cpu_seconds);
    double in_fmus_cpu = 0;
    for (std::size_t i = 0; i < plan.system->components().size(); ++i) {
      const double v = i < r.components.size() ? r.components[i].do_step_cpu_s : nan;
      row.push_back(v);
      if (std::isfinite(v)) in_fmus_cpu += v;
    }
    row.push_back(r.components.empty() ? nan : r.summary.cpu_seconds - in_fmus_cpu);
    row.push_back(st.load_end);
    w.write_row(row);
  }
}

}  // namespace

std::vector<fs::path> write_inputs(const StudyPlan& plan) {
  std::vector<fs::path> files;
  const fs::path dir = plan.options.out_dir / "inputs";
  fs::create_directories(dir);
  for (const auto& s : plan.scenarios) {
    const fs::path f = dir / (std::string(file_key(s.scenario)) + "_inputs.csv");
    cycles::write_scenario_csv(f, s.inputs, {"made by: dieselmpc paper (the study's exogenous inputs for this scenario)"});
    files.push_back(f);
  }
  return files;
}

Outputs write_outputs(const StudyPlan& plan, const StudyRun& st) {
  Outputs out;
  const fs::path& dir = plan.options.out_dir;
  fs::create_directories(dir);

  // Tables: runs with KPIs whose scenario has its baseline (the % changes need it).
  std::vector<study::RunResult> results, without_baseline;
  for (const auto& r : st.runs) {
    if (!r.result) continue;
    const RunOutcome* base = st.find(r.scenario, Tuning::Baseline);
    if (!base || !base->result) {
      // Not asked for: a note; asked for and failed: a problem.
      (base ? out.problems : out.notes)
          .push_back(display_name(r) + ": not in Tables 2-5: its scenario has no finished baseline (w/o EMPC) run");
      without_baseline.push_back(*r.result);
      continue;
    }
    results.push_back(*r.result);
  }
  if (results.empty() && without_baseline.empty()) {
    out.problems.push_back("no run finished with KPIs: no tables");
  } else if (results.empty()) {
    // No % changes without a baseline, but the runs' own KPIs are still worth having.
    csv::write_csv(dir / "runs.csv", study::runs_csv(without_baseline), study::csv_legend());
    out.tables_markdown = study::runs_markdown(without_baseline);
    write_text(dir / "tables.md", "# Study tables\n\n(no baseline run: no Tables 2-5)\n\n" + out.tables_markdown);
    out.files.insert(out.files.end(), {dir / "runs.csv", dir / "tables.md"});
  } else {
    try {
      for (auto& f : study::write_tables(dir, results)) out.files.push_back(f);
      out.tables_markdown = read_text(dir / "tables.md");
    } catch (const std::exception& e) {
      out.problems.push_back("tables: " + std::string(e.what()));
    }
  }

  std::vector<FigureEntry> figures;
  if (plan.options.figures) figures = write_figures(plan, st, out.problems);
  if (plan.options.figures && !results.empty()) {
    try {
      const auto checks = study::item5_targets(results);
      for (auto& f : write_target_figures(plan, st, checks, out.problems)) figures.push_back(std::move(f));
    } catch (const std::exception& e) {
      out.problems.push_back("target figures: " + std::string(e.what()));
    }
  }
  for (const auto& f : figures) out.files.push_back(f.file);

  out.summary_markdown = "**Run summary**\n\n" + summary_markdown(plan, st);
  write_text(dir / "summary.md", "# dieselmpc paper\n\n" + out.summary_markdown);
  write_summary_csv(dir / "summary.csv", plan, st);
  out.files.push_back(dir / "summary.md");
  out.files.push_back(dir / "summary.csv");

  // One page with everything.
  std::ostringstream rep;
  const StudyOptions& o = plan.options;
  rep << "# dieselmpc paper: the study of the paper's Sec. 4\n\n"
      << "- system: `" << o.system_file.string() << "`" << (o.fmu_dir ? ", FMUs from `" + o.fmu_dir->string() + "`" : "")
      << "\n- tunings: `" << o.tuning_dir.string() << "` (bound to component `" << o.names.controller << "`)\n";
  if (!plan.param_overrides.empty()) {
    rep << "- set after the bindings and each tuning (--param):";
    for (const auto& [name, value] : plan.param_overrides) rep << " `" << name << "=" << value << "`";
    rep << "\n";
  }
  rep
      << "- communication step " << plan.step_s << " s; KPIs after the warm-up (30 s step/ramp, 100 s cycles)"
      << (o.duration_s ? "; shortened study: " + fmt("%g", *o.duration_s) + " s after each warm-up" : "") << "\n"
      << "- tracking error: actual - EMPC-adjusted target; steady state = target within " << o.steady_band_p_im_kPa
      << " kPa (p_im) / " << o.steady_band_chi_egr_pct << " % (chi_egr) for " << o.steady_min_s << " s\n\n"
      << "## FMU resources\n\n" << fmu_resources_markdown(plan.fmu_resources) << "\n"
      << "## Runs\n\n" << out.summary_markdown << "\n";
  if (!out.tables_markdown.empty()) rep << "## Tables\n\n" << out.tables_markdown << "\n";
  if (!figures.empty()) {
    rep << "## Figures\n\n| file | what |\n| --- | --- |\n";
    for (const auto& f : figures)
      rep << "| [" << fs::relative(f.file, dir).string() << "](" << fs::relative(f.file, dir).string() << ") | " << f.what << " |\n";
    rep << "\n";
  }
  bool any_log = false;
  for (const auto& r : st.runs) {
    if (r.fmu_log.empty()) continue;
    if (!any_log) rep << "## FMU warnings\n\n";
    any_log = true;
    rep << "- " << display_name(r) << ":\n";
    for (const auto& line : r.fmu_log) rep << "  - " << line << "\n";
  }
  if (any_log) rep << "\n";
  if (!out.problems.empty() || !out.notes.empty()) {
    rep << "## Not produced\n\n";
    for (const auto& p : out.notes) rep << "- " << p << "\n";
    for (const auto& p : out.problems) rep << "- " << p << "\n";
  }
  write_text(dir / "report.md", rep.str());
  out.files.push_back(dir / "report.md");
  return out;
}

}  // namespace dieselmpc::paper
