// `dieselmpc sweep`, `sweep collect`, `sweep task` on the command table: master/sweep/include/dieselmpc/sweep/command.hpp.
#include "command_line.hpp"
#include "dieselmpc/sweep/command.hpp"

namespace dieselmpc::cli {

namespace {
const char* kUsage = R"(usage: dieselmpc sweep SPEC [options]          run a sweep (what is not done yet)
       dieselmpc sweep collect DIR [--no-figures]  merge its results: sweep.csv, Pareto front, figure
       dieselmpc sweep task DIR --batch FILE --index I [--runs-per-task K] [--jobs N]
                                                   one SLURM array task (what --engine slurm submits)

SPEC is a sweep spec (docs/sweep.md; resources/sweeps/ has examples): base system and tuning, the swept
parameters (grid, list or a seeded Latin hypercube), scenarios, repeat seeds, the paper's tunings as
references, the KPIs and the Pareto objectives. It expands to a manifest of runs with stable ids in DIR;
each run writes DIR/results/<id>.result. Rerunning skips the runs whose results are complete and check,
reruns failed and missing ones, and refuses a folder holding another spec's or binary's results.

  --out DIR             sweep folder (default: out/sweep/<spec name>)
  --engine threads      in process, --jobs runs at a time (default: the machine's cores); the default
  --engine slurm        a SLURM job array (sbatch must be in PATH; DIR on a file system all nodes see):
    --throttle N          at most N array tasks at once (the array's %N; default: no limit)
    --cpus-per-task N     CPUs per task, runs of a task done N at a time (default 1)
    --runs-per-task K     runs per array task (default 1)
    --time T              time limit per task (sbatch --time, e.g. 00:20:00)
    --partition P         partition (default: the cluster's default)
    --sbatch-arg ARG      one more sbatch option, as given (repeatable)
    --no-wait             return after submitting (default: wait for the array, then report)
  --jobs N              runs in parallel (threads engine)
  --fmu-dir DIR         FMU sources looked up here first (default: the build's fmus/)
  --calibration DIR     full-load curve and torque<->fuel map for the cycles (default: resources/calibration)
  --dry-run             write the manifest and list what would run, run nothing
  --quiet               no progress lines
Exit status 0 when every run of the sweep is done, 1 otherwise, 2 for a command-line mistake.
)";
// One sweep folder as the only positional argument of `collect` and `task`.
std::function<void(const std::string&)> one_folder(std::string& dir, const std::string& what) {
  return [&dir, what](const std::string& arg) {
    if (!dir.empty()) throw UsageError(what + " takes one sweep folder");
    dir = arg;
  };
}

}  // namespace

std::vector<Command> sweep_commands(CLI::App& root) {
  auto o = std::make_shared<sweep::SweepOptions>();
  sweep::SlurmOptions& so = o->slurm;
  CLI::App* app = add_command(root, "sweep", kUsage);
  app->require_subcommand(0, 1);
  text(*app, "--out", o->out);
  value(*app, "--engine", [o](const std::string& s) {
    if (s != "threads" && s != "slurm") throw UsageError("--engine: threads or slurm, not '" + s + "'");
    o->engine = s;
  });
  count(*app, "--jobs", o->jobs);
  text(*app, "--fmu-dir", o->fmu_dir);
  text(*app, "--calibration", o->calibration_dir);
  value(*app, "--throttle", [&so](const std::string& s) { so.throttle = static_cast<unsigned>(non_negative_integer("--throttle", s)); });
  value(*app, "--cpus-per-task", [&so](const std::string& s) {
    const unsigned long long u = non_negative_integer("--cpus-per-task", s);
    if (u == 0) throw UsageError("--cpus-per-task must be at least 1");
    so.cpus_per_task = static_cast<unsigned>(u);
  });
  value(*app, "--runs-per-task", [&so](const std::string& s) {
    const unsigned long long u = non_negative_integer("--runs-per-task", s);
    if (u == 0) throw UsageError("--runs-per-task must be at least 1");
    so.runs_per_task = u;
  });
  text(*app, "--time", so.time_limit);
  text(*app, "--partition", so.partition);
  texts(*app, "--sbatch-arg", so.sbatch_args);
  set_false(*app, "--no-wait", so.wait);
  set_true(*app, "--dry-run", o->dry_run);
  set_true(*app, "-q,--quiet", o->quiet);
  auto spec = [o](const std::string& arg) {
    if (!o->spec_file.empty()) throw UsageError("one spec file expected, got a second: '" + arg + "'");
    o->spec_file = arg;
  };
  auto run = [o, app] {
    bool any_option = false;
    for (const CLI::Option* opt : app->get_options()) any_option = any_option || opt->count() > 0;
    if (o->spec_file.empty() && !any_option) throw UsageError("sweep needs a spec file (or: collect DIR)");
    return sweep::run(*o);
  };

  auto c = std::make_shared<sweep::CollectOptions>();
  CLI::App* collect = add_command(*app, "collect", kUsage);
  set_false(*collect, "--no-figures", c->figures);

  auto t = std::make_shared<sweep::TaskOptions>();
  CLI::App* task = add_command(*app, "task", kUsage);
  text(*task, "--batch", t->batch);
  value(*task, "--index", [t](const std::string& s) {
    t->index = non_negative_integer("--index", s);
    t->index_given = true;
  });
  count(*task, "--runs-per-task", t->runs_per_task);
  count(*task, "--jobs", t->jobs);

  return {{app, kUsage, spec, run},
          {collect, kUsage, one_folder(c->dir, "collect"), [c] { return sweep::collect(*c); }},
          {task, kUsage, one_folder(t->dir, "task"), [t] { return sweep::task(*t); }}};
}

}  // namespace dieselmpc::cli
