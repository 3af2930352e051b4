// dieselmpc sweep, sweep collect, sweep task (sweep/command.hpp).
#include "dieselmpc/sweep/command.hpp"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "dieselmpc/common/usage_error.hpp"
#include "dieselmpc/datadir/datadir.hpp"
#include "dieselmpc/sweep/collect.hpp"
#include "engine.hpp"
#include "dieselmpc/sweep/results.hpp"
#include "dieselmpc/sweep/slurm.hpp"
#include "dieselmpc/sweep/sweep.hpp"


namespace fs = std::filesystem;

namespace dieselmpc::sweep {

namespace {

fs::path self_binary() {
  std::error_code ec;
  const fs::path p = fs::read_symlink("/proc/self/exe", ec);
  if (ec) throw SweepError("cannot find this dieselmpc binary (/proc/self/exe): " + ec.message());
  return p;
}

}  // namespace

std::string default_fmu_dir() { return datadir::fmu_dir().string(); }
std::string default_calibration_dir() { return (datadir::resources_dir() / "calibration").string(); }

int collect(const CollectOptions& o) {
  const std::string& dir = o.dir;
  const bool figures = o.figures;
  if (dir.empty()) throw UsageError("collect needs the sweep folder");
  const Collected c = collect(dir, figures);
  std::fputs(c.report_markdown.c_str(), stdout);
  std::fflush(stdout);
  for (const auto& f : c.files) std::fprintf(stderr, "dieselmpc sweep collect: wrote %s\n", f.string().c_str());
  std::fprintf(stderr, "dieselmpc sweep collect: %zu of %zu runs done, %zu failed, %zu missing, %zu invalid\n", c.done,
               c.runs.size(), c.failed, c.missing, c.invalid);
  return c.done == c.runs.size() ? 0 : 1;
}

int task(const TaskOptions& o) {
  const std::string &dir = o.dir, &batch = o.batch;
  const unsigned long long index = o.index, per = o.runs_per_task, jobs = o.jobs;
  if (dir.empty() || batch.empty() || !o.index_given) throw UsageError("task needs DIR, --batch FILE and --index I");
  const ManifestHeader m = read_manifest(dir);
  PrepareOptions po;
  if (!m.fmu_dir.empty()) po.fmu_dir = m.fmu_dir;
  po.calibration_dir = m.calibration_dir;
  po.binary = self_binary();
  const Sweep sw = prepare(load_spec(m.spec), po);
  if (sw.spec_hash != m.spec_hash)
    throw SweepError("the spec, its tunings, system or scenario inputs changed since " + dir +
                            " was made (spec hash " + sw.spec_hash + ", manifest " + m.spec_hash + ")");
  if (sw.binary_hash != m.binary_hash)
    throw SweepError("this dieselmpc binary or its FMUs differ from those that made " + dir + " (binary hash " +
                            sw.binary_hash + ", manifest " + m.binary_hash + ")");
  const auto share = task_share(batch, index, per);
  // A requeued or resubmitted task skips the runs of its share that are done meanwhile.
  const auto pending = pending_runs(sw, dir);
  std::vector<std::string> todo;
  for (const auto& id : share)
    if (std::find(pending.begin(), pending.end(), id) != pending.end()) todo.push_back(id);
  const char* job = std::getenv("SLURM_ARRAY_JOB_ID");
  const std::string engine = "slurm:" + std::string(job ? job : "?") + "_" + std::to_string(index);
  std::fprintf(stderr, "dieselmpc sweep task %llu: %zu runs (%zu already done)\n", index, todo.size(), share.size() - todo.size());
  const auto rep = run_in_process(sw, dir, todo, static_cast<unsigned>(jobs), engine, stderr);
  return rep.failed == 0 ? 0 : 1;
}

int run(const SweepOptions& o) {
  const std::string &spec_file = o.spec_file, &out = o.out, &engine = o.engine, &fmu_dir = o.fmu_dir,
                    &calibration = o.calibration_dir;
  const unsigned long long jobs = o.jobs;
  const bool quiet = o.quiet, dry = o.dry_run;
  const SlurmOptions& so = o.slurm;
  if (engine != "threads" && engine != "slurm") throw UsageError("--engine: threads or slurm, not '" + engine + "'");
  if (spec_file.empty()) throw UsageError("sweep needs a spec file");
  std::FILE* progress = quiet ? nullptr : stderr;

  PrepareOptions po;
  if (fmu_dir != "none" && !fmu_dir.empty()) po.fmu_dir = fs::absolute(fmu_dir);
  po.calibration_dir = fs::absolute(calibration);
  po.binary = self_binary();
  const Sweep sw = prepare(load_spec(spec_file), po);
  for (const auto& w : sw.plan.system->warnings()) std::fprintf(stderr, "warning: %s\n", w.c_str());
  const fs::path dir = fs::absolute(out.empty() ? fs::path("out") / "sweep" / fs::path(spec_file).stem() : fs::path(out));
  fs::create_directories(dir);
  write_or_check_manifest(sw, dir);
  std::vector<std::string> why;
  const auto pending = pending_runs(sw, dir, &why);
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
    const auto rep = run_in_process(sw, dir, pending, static_cast<unsigned>(jobs), "threads", progress);
    for (const auto& f : rep.failures) std::fprintf(stderr, "dieselmpc sweep: FAILED %s\n", f.c_str());
    std::fprintf(stderr, "dieselmpc sweep: %zu ok, %zu failed in %.1f s wall; next: dieselmpc sweep collect %s\n", rep.ok,
                 rep.failed, rep.wall_s, dir.string().c_str());
  } else {
    const auto sub = submit_slurm(sw, dir, pending, so, progress);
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
  const auto left = pending_runs(sw, dir, &left_why);
  for (const auto& w : left_why) std::fprintf(stderr, "dieselmpc sweep: not done: %s\n", w.c_str());
  if (!left.empty())
    std::fprintf(stderr, "dieselmpc sweep: %zu of %zu runs not done (%zu without a result); run the same command again to rerun them\n",
                 left.size(), sw.runs.size(), left.size() - left_why.size());
  return left.empty() ? 0 : 1;
}

}  // namespace dieselmpc::sweep
