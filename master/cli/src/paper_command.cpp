// `dieselmpc paper` on the command table: master/paper/include/dieselmpc/paper/command.hpp.
#include "command_line.hpp"
#include "dieselmpc/paper/command.hpp"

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
  --param C.V=VALUE   set a start value or parameter of component C of the system, after its bindings and
                      each run's tuning (e.g. nn.weights_file=/x/w.txt, mpc.soot_max=7); repeatable
  --step-ramp FILE    the step/ramp case's breakpoints (default: cycles/step_ramp.csv; `retarget` writes one per plant)
  --every N           time-series CSV: one communication point in N (default 1; KPIs use the CSV)
  --no-figures        tables and time series only
  --quiet             no progress lines
)";
// A list the plan refuses (unknown or repeated names) is a command-line mistake.
template <class Parse>
auto parsed_list(Parse parse, const std::string& s) {
  try {
    return parse(s);
  } catch (const paper::PaperError& e) {
    throw UsageError(e.what());
  }
}

}  // namespace

Command paper_command(CLI::App& root) {
  auto o = std::make_shared<paper::PaperOptions>();
  paper::StudyOptions& s = o->study;
  CLI::App* app = add_command(root, "paper", kUsage);
  path(*app, "--out", s.out_dir);
  value(*app, "--scenarios", [&s](const std::string& v) { s.scenarios = parsed_list(paper::parse_scenarios, v); });
  value(*app, "--tunings", [&s](const std::string& v) { s.tunings = parsed_list(paper::parse_tunings, v); });
  value(*app, "--jobs", [&s](const std::string& v) { s.jobs = static_cast<unsigned>(non_negative_integer("--jobs", v)); });
  value(*app, "--duration", [&s](const std::string& v) { s.duration_s = finite_number("--duration", v); });
  path(*app, "--system", s.system_file);
  text(*app, "--fmu-dir", o->fmu_dir);
  path(*app, "--tuning-dir", s.tuning_dir);
  text(*app, "--controller", s.names.controller);
  text(*app, "--plant", s.names.plant);
  text(*app, "--emissions", s.names.emissions);
  text(*app, "--physics", s.names.physics);
  path(*app, "--calibration", s.calibration_dir);
  texts(*app, "--param", s.params);
  path(*app, "--step-ramp", s.step_ramp_file);
  value(*app, "--every", [&s](const std::string& v) { s.record_every = non_negative_integer("--every", v); });
  set_false(*app, "--no-figures", s.figures);
  set_true(*app, "-q,--quiet", o->quiet);
  return {app, kUsage, nullptr, [o] { return paper::run(*o); }};
}

}  // namespace dieselmpc::cli
