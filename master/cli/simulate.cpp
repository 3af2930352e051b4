// dieselmpc simulate: run a system (.ssd) or a single FMU; results to CSV.
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <functional>
#include <filesystem>
#include <limits>
#include <memory>
#include <sstream>

#include "algorithm/execution.hpp"
#include "cli/fmu_dir.hpp"
#include "cli/subcommands.hpp"
#include "observers/csv_recorder.hpp"
#include "observers/kpi.hpp"
#include "observers/progress.hpp"
#include "system/system.hpp"

namespace fs = std::filesystem;
using namespace dieselmpc::master;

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
  --fmu-dir DIR           look the .ssd's FMU sources up in DIR first (e.g. build/fmus), then next
                          to the .ssd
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

std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ','))
    if (!item.empty()) out.push_back(item);
  return out;
}

}  // namespace

int simulate_main(int argc, char** argv) {
  Args a(argc, argv, "simulate");
  std::string kpi_list;
  std::string fmu_dir;
  double kpi_from = -std::numeric_limits<double>::infinity();
  std::string target, algorithm = "gauss-seidel", interpolation = "linear", time_column, output, record;
  std::vector<std::string> inputs, params;
  ExecutionOptions opt;
  LoadOptions load;
  unsigned long long every = 1, halvings = 6;
  bool quiet = false, break_loops = false;
  while (!a.done()) {
    std::string s;
    double d;
    if (a.flag("--help") || a.flag("-h")) {
      std::fputs(kUsage, stdout);
      return 0;
    }
    if (a.option("--start", d)) opt.start = d;
    else if (a.option("--stop", d)) opt.stop = d;
    else if (a.option("--step", d)) opt.step = d;
    else if (a.option("--tolerance", d)) opt.tolerance = d;
    else if (a.option("--algorithm", algorithm)) {}
    else if (a.option("--input", s)) inputs.push_back(s);
    else if (a.option("--interpolation", interpolation)) {}
    else if (a.option("--time-column", time_column)) {}
    else if (a.option("--param", s)) params.push_back(s);
    else if (a.option("--fmu-dir", fmu_dir)) {}
    else if (a.option("--output", output)) {}
    else if (a.option("-o", output)) {}
    else if (a.option("--record", record)) {}
    else if (a.option("--kpi", kpi_list)) {}
    else if (a.option("--kpi-from", d)) kpi_from = d;
    else if (a.option("--every", every)) {}
    else if (a.flag("--retry")) opt.retry_smaller_step = true;
    else if (a.option("--max-halvings", halvings)) opt.max_halvings = static_cast<int>(halvings);
    else if (a.flag("--fmu-log")) opt.fmu_debug_logging = true;
    else if (a.flag("--quiet") || a.flag("-q")) quiet = true;
    else if (a.flag("--strict")) load.strict = true;
    else if (a.flag("--isolate")) load.isolated = true;
    else if (a.option("--call-timeout", d)) load.call_timeout_seconds = d;
    else if (a.flag("--break-loops")) break_loops = true;
    else if (target.empty()) target = a.positional();
    else a.unknown();
  }
  if (target.empty()) throw UsageError("missing the system (.ssd) or FMU to simulate");
  if (algorithm == "gauss-seidel" || algorithm == "gs") opt.algorithm = Algorithm::GaussSeidel;
  else if (algorithm == "jacobi") opt.algorithm = Algorithm::Jacobi;
  else throw UsageError("--algorithm " + algorithm + ": expected gauss-seidel or jacobi");
  Interpolation mode;
  if (interpolation == "linear") mode = Interpolation::Linear;
  else if (interpolation == "hold" || interpolation == "zoh") mode = Interpolation::ZeroOrderHold;
  else throw UsageError("--interpolation " + interpolation + ": expected linear or hold");
  if (every == 0) throw UsageError("--every must be at least 1");

  // The FMU log: errors and warnings always reach the terminal; everything with --fmu-log.
  const bool all_log = opt.fmu_debug_logging;
  opt.log_sink = [all_log](const std::string& inst, fmi2Status st, const std::string& cat, const std::string& msg) {
    if (all_log || st >= fmi2Warning)
      std::fprintf(stderr, "[%s] %s%s%s: %s\n", inst.c_str(), to_string(st), cat.empty() ? "" : " ", cat.c_str(), msg.c_str());
  };

  const fs::path path(target);
  std::unique_ptr<System> sys;
  std::string single;  // component name when simulating one FMU
  if (path.extension() == ".fmu" && !fmu_dir.empty())
    throw UsageError("--fmu-dir applies to a system file (.ssd), not to a single FMU");
  if (path.extension() == ".fmu") {
    SystemSpec spec;
    spec.file = path;
    spec.name = path.stem().string();
    auto fmu = Fmu::load(path, load);  // read once for the default experiment; the system loads its own
    const auto& md = fmu->model_description();
    single = md.co_simulation->model_identifier;
    SspComponent c;
    c.name = single;
    c.source = path;
    c.source_text = path.string();
    spec.components.push_back(c);
    if (md.default_experiment) {
      spec.start_time = md.default_experiment->start_time;
      spec.stop_time = md.default_experiment->stop_time;
      spec.step_size = md.default_experiment->step_size;
    }
    sys = std::make_unique<System>(build_system(spec, params, load, break_loops));
  } else {
    SystemSpec spec = parse_ssd(path);
    if (!fmu_dir.empty()) resolve_fmu_sources(spec, fmu_dir);
    sys = std::make_unique<System>(build_system(std::move(spec), params, load, break_loops));
  }
  for (const auto& w : sys->warnings()) std::fprintf(stderr, "warning: %s\n", w.c_str());

  Execution exe(*sys, opt);
  for (const auto& file : inputs) {
    auto series = load_input_csv(file, mode, time_column);
    if (!single.empty())
      for (auto& [name, ts] : series)
        if (name.find('.') == std::string::npos) name = single + "." + name;
    auto unmatched = exe.set_inputs(series);
    // At most 20 named: a file with a million stray columns must not print a million lines.
    for (std::size_t i = 0; i < unmatched.size() && i < 20; ++i)
      std::fprintf(stderr, "warning: %s: column '%.80s' matches no system input (ignored)\n", file.c_str(),
                   unmatched[i].c_str());
    if (unmatched.size() > 20)
      std::fprintf(stderr, "warning: %s: %zu more columns match no system input (ignored)\n", file.c_str(),
                   unmatched.size() - 20);
  }
  if (output.empty()) output = sys->spec().name + "_results.csv";
  auto columns = split_list(record);
  if (!single.empty())
    for (auto& c : columns)
      if (c.find('.') == std::string::npos) c = single + "." + c;
  auto recorder = record_csv(exe, output, columns, every);
  auto kpi_names = split_list(kpi_list);
  if (!single.empty())
    for (auto& c : kpi_names)
      if (c.find('.') == std::string::npos) c = single + "." + c;
  std::shared_ptr<KpiObserver> kpis;
  if (!kpi_names.empty()) kpis = add_kpis(exe, kpi_names, kpi_from);
  if (!quiet) exe.add_observer(std::make_shared<ProgressObserver>(stderr));
  RunSummary summary;
  // An in-process FMU that calls exit() must not end the run with status 0 as if it had succeeded:
  // while the run is on, exit() keeps the rows and ends with status 1 (--isolate names the call).
  static std::function<void()> on_exit_during_run;
  static pid_t armed_in = 0;  // an isolated FMU's child process (a fork) inherits the handler: not there
  armed_in = ::getpid();
  on_exit_during_run = [&recorder, &output, &exe] {
    if (::getpid() != armed_in) return;
    recorder->failed(exe, "exit() called");  // flushes the rows
    std::fprintf(stderr, "dieselmpc simulate: error: an FMU called exit() during the run (run with --isolate to see "
                         "which component and call); %zu rows kept in %s\n", recorder->rows(), output.c_str());
    std::fflush(stderr);
    ::_exit(1);
  };
  static const bool registered = std::atexit([] { if (on_exit_during_run) on_exit_during_run(); }) == 0;
  (void)registered;
  struct Disarm {
    ~Disarm() { on_exit_during_run = nullptr; }
  } disarm;
  try {
    summary = exe.run();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dieselmpc simulate: error: %s\n", e.what());
    if (recorder->rows() > 0)
      std::fprintf(stderr, "dieselmpc simulate: %zu rows kept in %s\n", recorder->rows(), output.c_str());
    return 1;
  }
  if (!exe.step_note().empty()) std::fprintf(stderr, "note: %s\n", exe.step_note().c_str());
  if (!summary.terminated_by.empty()) std::fprintf(stderr, "note: %s\n", summary.terminated_by.c_str());
  if (!quiet) std::fprintf(stderr, "%s; %zu rows in %s\n", format_summary(summary).c_str(), recorder->rows(), output.c_str());
  if (kpis) std::fputs(format_kpis(kpis->kpis()).c_str(), stdout);
  return 0;
}

}  // namespace dieselmpc::cli
