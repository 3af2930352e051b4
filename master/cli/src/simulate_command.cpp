// `dieselmpc simulate` on the command table: master/simulate/include/dieselmpc/simulate/simulate.hpp.
#include "command_line.hpp"
#include "dieselmpc/simulate/simulate.hpp"

namespace dieselmpc::cli {

namespace {
const char* kUsage = R"(usage: dieselmpc simulate SYSTEM.ssd|MODEL.fmu [options]

Runs the system with a fixed communication step and writes the results to CSV (names row, units
row, one row per communication point; flushed as it goes, so a failed run keeps its rows).

  --start T, --stop T     simulated interval [s]   (default: the .ssd/.fmu DefaultExperiment)
  --step H                communication step [s]    (default: the .ssd annotation / .fmu stepSize)
  --algorithm A           gauss-seidel (default) or jacobi
  --input FILE.csv        exogenous inputs: a time column and one column per system input
                          (or component.variable); repeatable
  --interpolation M       linear (default) or hold (zero-order hold) for --input
  --time-column NAME      the time column of --input (default: the first column)
  --fmu-dir DIR           look the .ssd's FMU sources up in DIR first, then next to the .ssd
                          (default: the build's fmus/ when it exists; 'none': next to the .ssd only)
  --param C.V=VALUE       set a parameter/start value before initialization; repeatable
  --output FILE.csv       results file (default: <system name>_results.csv)
  --record A,B,...        record these signals (default: every connected output, system inputs and outputs)
  --every N               record one communication point in N (default 1)
  --kpi A,B,...           print integral, mean, min, max (with times) and final value of these
                          signals at the end (to stdout)
  --kpi-from T            KPIs from time T on (e.g. after a warm-up; default: the whole run)
  --retry                 on fmi2Discard/fmi2Error redo the step in halves (needs FMU state)
  --max-halvings N        depth of --retry (default 6)
  --tolerance TOL         passed to fmi2SetupExperiment
  --fmu-log               enable the FMUs' debug logging and print every message
  --break-loops           break algebraic loops with a one-step delay on the connection that
                          closes each (named in a warning) instead of refusing the system
  --strict                refuse FMUs that break any FMI 2.0 rule (default: warn, refuse only
                          ambiguous variables)
  --isolate               run each FMU in a process of its own: a crash, hang or exit() of an FMU
                          becomes an error naming component, call, time and signal (rows kept)
  --call-timeout S        with --isolate: longest an FMI call may take [s] (default 600; 0 = none)
  --quiet                 no summary line, no progress
)";
}  // namespace

Command simulate_command(CLI::App& root) {
  auto o = std::make_shared<simulate::SimulateOptions>();
  master::ExecutionOptions& e = o->execution;
  master::LoadOptions& l = o->load;
  CLI::App* app = add_command(root, "simulate", kUsage);
  value(*app, "--start", [&e](const std::string& s) { e.start = finite_number("--start", s); });
  value(*app, "--stop", [&e](const std::string& s) { e.stop = finite_number("--stop", s); });
  value(*app, "--step", [&e](const std::string& s) { e.step = finite_number("--step", s); });
  value(*app, "--tolerance", [&e](const std::string& s) { e.tolerance = finite_number("--tolerance", s); });
  text(*app, "--algorithm", o->algorithm);
  texts(*app, "--input", o->inputs);
  text(*app, "--interpolation", o->interpolation);
  text(*app, "--time-column", o->time_column);
  texts(*app, "--param", o->params);
  value(*app, "--fmu-dir", [o](const std::string& s) { o->fmu_dir = s; });
  text(*app, "-o,--output", o->output);
  text(*app, "--record", o->record);
  text(*app, "--kpi", o->kpis);
  number(*app, "--kpi-from", o->kpi_from);
  count(*app, "--every", o->every);
  set_true(*app, "--retry", e.retry_smaller_step);
  value(*app, "--max-halvings", [&e](const std::string& s) { e.max_halvings = static_cast<int>(non_negative_integer("--max-halvings", s)); });
  set_true(*app, "--fmu-log", e.fmu_debug_logging);
  set_true(*app, "-q,--quiet", o->quiet);
  set_true(*app, "--strict", l.strict);
  set_true(*app, "--isolate", l.isolated);
  number(*app, "--call-timeout", l.call_timeout_seconds);
  set_true(*app, "--break-loops", o->break_loops);
  auto positional = [o](const std::string& arg) {
    if (!o->target.empty()) throw UsageError("unknown option '" + arg + "'");
    o->target = arg;
  };
  return {app, kUsage, positional, [o] { return simulate::run(*o); }};
}

}  // namespace dieselmpc::cli
