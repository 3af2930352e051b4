// dieselmpc simulate (simulate/simulate.hpp).
#include "dieselmpc/simulate/simulate.hpp"

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <functional>
#include <filesystem>
#include <limits>
#include <memory>
#include <sstream>

#include "dieselmpc/algorithm/execution.hpp"
#include "dieselmpc/common/usage_error.hpp"
#include "dieselmpc/observers/csv_recorder.hpp"
#include "dieselmpc/observers/kpi.hpp"
#include "dieselmpc/observers/progress.hpp"
#include "dieselmpc/system/fmu_dir.hpp"
#include "dieselmpc/datadir/datadir.hpp"
#include "dieselmpc/import/archive.hpp"
#include "dieselmpc/system/system.hpp"

namespace fs = std::filesystem;
using namespace dieselmpc::master;

namespace dieselmpc::simulate {

namespace {

std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ','))
    if (!item.empty()) out.push_back(item);
  return out;
}

}  // namespace

int run(const SimulateOptions& o) {
  const std::string& target = o.target;
  const std::string &algorithm = o.algorithm, &interpolation = o.interpolation, &time_column = o.time_column,
                    &record = o.record;
  const std::vector<std::string>& inputs = o.inputs;
  const std::vector<std::string>& params = o.params;
  const LoadOptions& load = o.load;
  const double kpi_from = o.kpi_from;
  const unsigned long long every = o.every;
  const bool quiet = o.quiet, break_loops = o.break_loops;
  ExecutionOptions opt = o.execution;
  std::string output = o.output;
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
  if (path.extension() == ".fmu" && o.fmu_dir)
    throw UsageError("--fmu-dir applies to a system file (.ssd), not to a single FMU");
  // The default folder only when it exists (an installation without FMUs runs the .ssd's own sources).
  std::string fmu_dir = o.fmu_dir.value_or(datadir::fmu_dir().string());
  if (fmu_dir == "none" || (!o.fmu_dir && !fs::is_directory(fmu_dir))) fmu_dir.clear();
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
  auto kpi_names = split_list(o.kpis);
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
    master::remove_live_temp_dirs();  // _exit skips the destructors that remove the extracted FMUs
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

}  // namespace dieselmpc::simulate
