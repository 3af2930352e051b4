#include "dieselmpc/sweep/slurm.hpp"

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <spawn.h>
#include <sstream>
#include <sys/wait.h>
#include <unistd.h>

#include "dieselmpc/sweep/results.hpp"

extern char** environ;

namespace fs = std::filesystem;

namespace dieselmpc::sweep {

namespace {

std::string trim(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r' || s.back() == ' ')) s.pop_back();
  return s;
}

// Single quotes for the task script: every byte literal.
std::string shell_quote(const std::string& s) {
  std::string o = "'";
  for (char c : s) o += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return o + "'";
}

}  // namespace

CommandResult run_command(const std::vector<std::string>& argv) {
  CommandResult r;
  int fd[2];
  if (pipe(fd) != 0) return r;
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_adddup2(&fa, fd[1], STDOUT_FILENO);
  posix_spawn_file_actions_addclose(&fa, fd[0]);
  posix_spawn_file_actions_addclose(&fa, fd[1]);
  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, args[0], &fa, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  close(fd[1]);
  if (rc != 0) {
    close(fd[0]);
    r.out = std::strerror(rc);
    return r;
  }
  char buf[4096];
  for (ssize_t n; (n = read(fd[0], buf, sizeof buf)) != 0;) {
    if (n < 0) {
      if (errno == EINTR) continue;
      break;
    }
    r.out.append(buf, static_cast<std::size_t>(n));
  }
  close(fd[0]);
  int st = 0;
  while (waitpid(pid, &st, 0) < 0 && errno == EINTR) {
  }
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : WIFSIGNALED(st) ? 128 + WTERMSIG(st) : -1;
  return r;
}

std::vector<std::string> task_share(const fs::path& batch, std::size_t index, std::size_t per) {
  std::ifstream in(batch);
  if (!in) throw SweepError(batch.string() + ": the batch's run list cannot be read");
  std::vector<std::string> ids;
  for (std::string l; std::getline(in, l);)
    if (!trim(l).empty()) ids.push_back(trim(l));
  if (per == 0) throw SweepError("--runs-per-task must be at least 1");
  if (index * per >= ids.size())
    throw SweepError(batch.string() + ": task " + std::to_string(index) + " has no runs (" + std::to_string(ids.size()) +
                     " runs, " + std::to_string(per) + " per task)");
  return {ids.begin() + static_cast<std::ptrdiff_t>(index * per),
          ids.begin() + static_cast<std::ptrdiff_t>(std::min(ids.size(), (index + 1) * per))};
}

Submission submit_slurm(const Sweep& sw, const fs::path& dir_in, const std::vector<std::string>& ids, const SlurmOptions& o,
                        std::FILE* progress) {
  if (ids.empty()) throw SweepError("submit_slurm: no runs to submit");
  if (o.runs_per_task == 0) throw SweepError("--runs-per-task must be at least 1");
  if (o.cpus_per_task == 0) throw SweepError("--cpus-per-task must be at least 1");
  const fs::path dir = fs::absolute(dir_in);
  const fs::path sd = dir / "slurm";
  fs::create_directories(sd / "logs");

  // An earlier submission still queued or running would run the same runs again.
  const fs::path last = sd / "last_job";
  if (fs::exists(last)) {
    std::ifstream in(last);
    std::string job;
    std::getline(in, job);
    if (!trim(job).empty()) {
      const CommandResult q = run_command({"squeue", "-h", "-j", trim(job), "-o", "%i %T"});
      if (q.status == 0 && !trim(q.out).empty())
        throw SweepError("job " + trim(job) + " from " + dir.string() + " is still queued or running:\n" + trim(q.out) +
                         "\nwait for it (or scancel it) before submitting again");
    }
  }

  std::size_t n = 0;
  fs::path batch;
  do batch = sd / ("batch-" + std::to_string(++n) + ".ids");
  while (fs::exists(batch));
  {
    std::ofstream out(batch);
    for (const auto& id : ids) out << id << "\n";
    if (!out) throw SweepError("writing " + batch.string() + " failed");
  }
  const fs::path script = sd / "task.sh";
  {
    std::ofstream out(script);
    // The task's FMU unpack folders go into a folder of its own, removed when the task ends, also when
    // it is cancelled (SLURM sends TERM to the shell and to dieselmpc): a killed task leaves nothing behind.
    out << "#!/bin/sh\n"
        << "# One array task of a dieselmpc sweep: its share of the batch's runs (docs/sweep.md).\n"
        << "tmp=$(mktemp -d \"${TMPDIR:-/tmp}/dmpc-sweep-task.XXXXXX\") || exit 1\n"
        << "trap 'rm -rf \"$tmp\"' EXIT\n"
        << "trap 'exit 143' TERM INT\n"
        << "TMPDIR=\"$tmp\" " << shell_quote(fs::absolute(sw.options.binary).string()) << " sweep task " << shell_quote(dir.string())
        << " --batch \"$1\" --index \"$SLURM_ARRAY_TASK_ID\" --runs-per-task " << o.runs_per_task << " --jobs "
        << o.cpus_per_task << "\n";
    if (!out) throw SweepError("writing " + script.string() + " failed");
  }
  fs::permissions(script, fs::perms::owner_exec | fs::perms::group_exec | fs::perms::others_exec, fs::perm_options::add);

  Submission s;
  s.batch = batch;
  s.tasks = (ids.size() + o.runs_per_task - 1) / o.runs_per_task;
  std::string array = "0-" + std::to_string(s.tasks - 1);
  if (o.throttle) array += "%" + std::to_string(o.throttle);
  std::vector<std::string> argv{"sbatch", "--parsable", "--job-name=dmpc-sweep", "--array=" + array,
                                "--cpus-per-task=" + std::to_string(o.cpus_per_task), "--ntasks=1",
                                "--output=" + (sd / "logs" / "%A_%a.out").string(), "--chdir=" + dir.string()};
  if (!o.time_limit.empty()) argv.push_back("--time=" + o.time_limit);
  if (!o.partition.empty()) argv.push_back("--partition=" + o.partition);
  for (const auto& a : o.sbatch_args) argv.push_back(a);
  argv.push_back(script.string());
  argv.push_back(batch.string());
  if (progress) {
    std::string cmd;
    for (const auto& a : argv) cmd += (cmd.empty() ? "" : " ") + a;
    std::fprintf(progress, "dieselmpc sweep: %zu runs as %zu array tasks: %s\n", ids.size(), s.tasks, cmd.c_str());
    std::fflush(progress);
  }
  const CommandResult r = run_command(argv);
  if (r.status < 0) throw SweepError("sbatch could not be started (" + r.out + "): is SLURM's client installed and in PATH?");
  // --parsable prints "jobid[;cluster]"; with --wait sbatch's status is the array's worst exit code.
  std::string id = trim(r.out);
  if (const auto nl = id.find('\n'); nl != std::string::npos) id = id.substr(0, nl);
  if (const auto semi = id.find(';'); semi != std::string::npos) id = id.substr(0, semi);
  if (id.empty() || id.find_first_not_of("0123456789") != std::string::npos)
    throw SweepError("sbatch failed (exit status " + std::to_string(r.status) + ")" + (r.out.empty() ? "" : ": " + trim(r.out)));
  s.job_id = id;
  std::ofstream(last) << id << "\n";
  if (!o.wait) return s;
  // Waiting is asking squeue until the array has left the queue: 0.5 s at first, then up to every 10 s.
  // (sbatch --wait polls at growing intervals of up to 32 s, which would add that much to every sweep.)
  double poll_s = 0.5;
  int failures = 0;
  while (true) {
    const CommandResult q = run_command({"squeue", "-h", "-j", id, "-o", "%i"});
    // squeue fails for a job slurmctld no longer knows (ended long ago) and when slurmctld is down; after
    // three failures in a row the wait ends and the result files say what is done.
    if (q.status == 0 && trim(q.out).empty()) break;
    failures = q.status == 0 ? 0 : failures + 1;
    if (failures >= 3) break;
    usleep(static_cast<useconds_t>(poll_s * 1e6));
    poll_s = std::min(10.0, poll_s * 1.5);
  }
  return s;
}

}  // namespace dieselmpc::sweep
