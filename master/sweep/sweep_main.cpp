// dieselmpc sweep: tuning sweeps over the closed loop on all cores or as a SLURM job array, resumable,
// and their merged results and Pareto front. docs/sweep.md.
#include <cstdio>
#include <cstdlib>
#include <string>
#include <unistd.h>

#include "cli/subcommands.hpp"
#include "sweep/collect.hpp"
#include "sweep/engine.hpp"
#include "sweep/results.hpp"
#include "sweep/slurm.hpp"
#include "sweep/sweep.hpp"
#include "dieselmpc/datadir/datadir.hpp"


namespace fs = std::filesystem;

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

fs::path self_binary() {
  std::error_code ec;
  const fs::path p = fs::read_symlink("/proc/self/exe", ec);
  if (ec) throw sweep::SweepError("cannot find this dieselmpc binary (/proc/self/exe): " + ec.message());
  return p;
}

int collect_main(Args& a) {
  std::string dir;
  bool figures = true;
  while (!a.done()) {
    if (a.flag("--help") || a.flag("-h")) {
      std::fputs(kUsage, stdout);
      return 0;
    }
    if (a.flag("--no-figures")) figures = false;
    else if (a.peek().rfind("-", 0) == 0) a.unknown();
    else if (dir.empty()) dir = a.positional();
    else throw UsageError("collect takes one sweep folder");
  }
  if (dir.empty()) throw UsageError("collect needs the sweep folder");
  const sweep::Collected c = sweep::collect(dir, figures);
  std::fputs(c.report_markdown.c_str(), stdout);
  std::fflush(stdout);
  for (const auto& f : c.files) std::fprintf(stderr, "dieselmpc sweep collect: wrote %s\n", f.string().c_str());
  std::fprintf(stderr, "dieselmpc sweep collect: %zu of %zu runs done, %zu failed, %zu missing, %zu invalid\n", c.done,
               c.runs.size(), c.failed, c.missing, c.invalid);
  return c.done == c.runs.size() ? 0 : 1;
}

int task_main(Args& a) {
  std::string dir, batch;
  unsigned long long index = 0, per = 1, jobs = 1;
  bool have_index = false;
  while (!a.done()) {
    if (a.option("--batch", batch)) {
    } else if (a.option("--index", index)) have_index = true;
    else if (a.option("--runs-per-task", per)) {
    } else if (a.option("--jobs", jobs)) {
    } else if (a.peek().rfind("-", 0) == 0) a.unknown();
    else if (dir.empty()) dir = a.positional();
    else throw UsageError("task takes one sweep folder");
  }
  if (dir.empty() || batch.empty() || !have_index) throw UsageError("task needs DIR, --batch FILE and --index I");
  const sweep::ManifestHeader m = sweep::read_manifest(dir);
  sweep::PrepareOptions po;
  if (!m.fmu_dir.empty()) po.fmu_dir = m.fmu_dir;
  po.calibration_dir = m.calibration_dir;
  po.binary = self_binary();
  const sweep::Sweep sw = sweep::prepare(sweep::load_spec(m.spec), po);
  if (sw.spec_hash != m.spec_hash)
    throw sweep::SweepError("the spec, its tunings, system or scenario inputs changed since " + dir +
                            " was made (spec hash " + sw.spec_hash + ", manifest " + m.spec_hash + ")");
  if (sw.binary_hash != m.binary_hash)
    throw sweep::SweepError("this dieselmpc binary or its FMUs differ from those that made " + dir + " (binary hash " +
                            sw.binary_hash + ", manifest " + m.binary_hash + ")");
  const auto share = sweep::task_share(batch, index, per);
  // A requeued or resubmitted task skips the runs of its share that are done meanwhile.
  const auto pending = sweep::pending_runs(sw, dir);
  std::vector<std::string> todo;
  for (const auto& id : share)
    if (std::find(pending.begin(), pending.end(), id) != pending.end()) todo.push_back(id);
  const char* job = std::getenv("SLURM_ARRAY_JOB_ID");
  const std::string engine = "slurm:" + std::string(job ? job : "?") + "_" + std::to_string(index);
  std::fprintf(stderr, "dieselmpc sweep task %llu: %zu runs (%zu already done)\n", index, todo.size(), share.size() - todo.size());
  const auto rep = sweep::run_in_process(sw, dir, todo, static_cast<unsigned>(jobs), engine, stderr);
  return rep.failed == 0 ? 0 : 1;
}

}  // namespace

int sweep_main(int argc, char** argv) {
  Args a(argc, argv, "sweep");
  if (a.done()) throw UsageError("sweep needs a spec file (or: collect DIR)");
  if (a.peek() == "collect") {
    (void)a.positional();
    return collect_main(a);
  }
  if (a.peek() == "task") {
    (void)a.positional();
    return task_main(a);
  }
  std::string spec_file, out, engine = "threads", fmu_dir = datadir::fmu_dir().string(),
              calibration = (datadir::resources_dir() / "calibration").string(), s;
  unsigned long long jobs = 0, u = 0;
  bool quiet = false, dry = false;
  sweep::SlurmOptions so;
  while (!a.done()) {
    if (a.flag("--help") || a.flag("-h")) {
      std::fputs(kUsage, stdout);
      return 0;
    }
    if (a.option("--out", out)) {
    } else if (a.option("--engine", engine)) {
      if (engine != "threads" && engine != "slurm") throw UsageError("--engine: threads or slurm, not '" + engine + "'");
    } else if (a.option("--jobs", jobs)) {
    } else if (a.option("--fmu-dir", fmu_dir)) {
    } else if (a.option("--calibration", calibration)) {
    } else if (a.option("--throttle", u)) so.throttle = static_cast<unsigned>(u);
    else if (a.option("--cpus-per-task", u)) {
      if (u == 0) throw UsageError("--cpus-per-task must be at least 1");
      so.cpus_per_task = static_cast<unsigned>(u);
    } else if (a.option("--runs-per-task", u)) {
      if (u == 0) throw UsageError("--runs-per-task must be at least 1");
      so.runs_per_task = u;
    } else if (a.option("--time", so.time_limit)) {
    } else if (a.option("--partition", so.partition)) {
    } else if (a.option("--sbatch-arg", s)) so.sbatch_args.push_back(s);
    else if (a.flag("--no-wait")) so.wait = false;
    else if (a.flag("--dry-run")) dry = true;
    else if (a.flag("--quiet") || a.flag("-q")) quiet = true;
    else if (a.peek().rfind("-", 0) == 0) a.unknown();
    else if (spec_file.empty()) spec_file = a.positional();
    else throw UsageError("one spec file expected, got a second: '" + a.peek() + "'");
  }
  if (spec_file.empty()) throw UsageError("sweep needs a spec file");
  std::FILE* progress = quiet ? nullptr : stderr;

  sweep::PrepareOptions po;
  if (fmu_dir != "none" && !fmu_dir.empty()) po.fmu_dir = fs::absolute(fmu_dir);
  po.calibration_dir = fs::absolute(calibration);
  po.binary = self_binary();
  const sweep::Sweep sw = sweep::prepare(sweep::load_spec(spec_file), po);
  for (const auto& w : sw.plan.system->warnings()) std::fprintf(stderr, "warning: %s\n", w.c_str());
  const fs::path dir = fs::absolute(out.empty() ? fs::path("out") / "sweep" / fs::path(spec_file).stem() : fs::path(out));
  fs::create_directories(dir);
  sweep::write_or_check_manifest(sw, dir);
  std::vector<std::string> why;
  const auto pending = sweep::pending_runs(sw, dir, &why);
  for (const auto& w : why) std::fprintf(stderr, "dieselmpc sweep: %s\n", w.c_str());
  if (progress)
    std::fprintf(progress, "dieselmpc sweep: %zu runs in %s (%zu done, %zu to run) on the %s engine\n", sw.runs.size(),
                 dir.string().c_str(), sw.runs.size() - pending.size(), pending.size(), engine.c_str());
  if (dry) {
    for (const auto& id : pending) std::printf("%s\n", id.c_str());
    return pending.empty() ? 0 : 1;
  }
  if (pending.empty()) {
    std::fprintf(stderr, "dieselmpc sweep: every run is done; next: dieselmpc sweep collect %s\n", dir.string().c_str());
    return 0;
  }
  if (engine == "threads") {
    const auto rep = sweep::run_in_process(sw, dir, pending, static_cast<unsigned>(jobs), "threads", progress);
    for (const auto& f : rep.failures) std::fprintf(stderr, "dieselmpc sweep: FAILED %s\n", f.c_str());
    std::fprintf(stderr, "dieselmpc sweep: %zu ok, %zu failed in %.1f s wall; next: dieselmpc sweep collect %s\n", rep.ok,
                 rep.failed, rep.wall_s, dir.string().c_str());
  } else {
    const auto sub = sweep::submit_slurm(sw, dir, pending, so, progress);
    if (!so.wait) {
      std::fprintf(stderr,
                   "dieselmpc sweep: submitted job %s (%zu array tasks); when it has ended run the same command again "
                   "(it resubmits what is not done) or dieselmpc sweep collect %s\n",
                   sub.job_id.c_str(), sub.tasks, dir.string().c_str());
      return 0;
    }
    std::fprintf(stderr, "dieselmpc sweep: job %s ended\n", sub.job_id.c_str());
  }
  std::vector<std::string> left_why;
  const auto left = sweep::pending_runs(sw, dir, &left_why);
  for (const auto& w : left_why) std::fprintf(stderr, "dieselmpc sweep: not done: %s\n", w.c_str());
  if (!left.empty())
    std::fprintf(stderr, "dieselmpc sweep: %zu of %zu runs not done (%zu without a result); run the same command again to rerun them\n",
                 left.size(), sw.runs.size(), left.size() - left_why.size());
  return left.empty() ? 0 : 1;
}

}  // namespace dieselmpc::cli
