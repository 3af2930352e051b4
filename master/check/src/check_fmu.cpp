#include "dieselmpc/check/check_fmu.hpp"

#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <set>
#include <sstream>

#include "dieselmpc/import/fmu.hpp"
#include "dieselmpc/md/model_description.hpp"
#include "dieselmpc/md/xml_io.hpp"

namespace fs = std::filesystem;
using namespace dieselmpc::master;

namespace dieselmpc::check {

namespace {

void silent_logger(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...) {}

// The calling sequence, run in a child process so that a crashing or hanging FMU is reported
// instead of taking the checker down. Each problem goes to `fd` as "E message" / "W ..." / "N ...".
void short_run(const std::shared_ptr<Fmu>& fmu, const CheckOptions& o, int fd) {
  auto say = [fd](char kind, const std::string& msg) {
    std::string line = std::string(1, kind) + " " + msg;
    for (auto& ch : line)
      if (ch == '\n') ch = '\x1f';  // one record per line; restored by the parent
    line += '\n';
    if (::write(fd, line.data(), line.size()) < 0) {}
  };
  const auto& md = fmu->model_description();
  const auto& api = fmu->api();
  const std::string where = fmu->file().filename().string();
  // 1. A wrong GUID must be refused.
  {
    auto cb = fmi2CallbackFunctions{silent_logger, std::calloc, std::free, nullptr, nullptr};
    std::string uri = fmu->resource_uri();
    fmi2Component c = api.instantiate("guid_probe", fmi2CoSimulation, "{not-the-guid}", uri.c_str(), &cb, fmi2False, fmi2False);
    if (c) {
      say('W', "fmi2Instantiate accepted a wrong GUID (importers rely on the FMU comparing it)");
      api.freeInstance(c);
    }
  }
  double start = md.default_experiment ? md.default_experiment->start_time.value_or(0.0) : 0.0;
  double stop = o.stop.value_or(md.default_experiment && md.default_experiment->stop_time ? *md.default_experiment->stop_time
                                                                                          : start + 1.0);
  double h = o.step.value_or((stop - start) / 10.0);
  if (!(stop > start) || !(h > 0)) {
    say('E', "short run: stop time must be after the start time and the step positive");
    return;
  }
  std::vector<const ScalarVariable*> outs;
  for (const auto& v : md.variables)
    if (v.causality == "output" && v.type != VarType::String) outs.push_back(&v);
  for (const auto& name : o.replay_ignore)
    if (std::none_of(outs.begin(), outs.end(), [&](const ScalarVariable* v) { return v->name == name; }))
      say('E', "--replay-ignore: '" + name + "' is not a Real, Integer or Boolean output");
  std::vector<bool> compared(outs.size(), true);
  for (std::size_t i = 0; i < outs.size(); ++i)
    compared[i] = std::find(o.replay_ignore.begin(), o.replay_ignore.end(), outs[i]->name) == o.replay_ignore.end();
  auto read = [&](Instance& in, const char* when, double t) {
    std::vector<double> vals;
    for (const auto* v : outs) {
      double x = in.get_as_double(*v);
      if (!std::isfinite(x)) say('E', "output '" + v->name + "' is " + std::to_string(x) + " " + when + " (t = " + std::to_string(t) + ")");
      vals.push_back(x);
    }
    return vals;
  };
  int steps = static_cast<int>(std::min(1000.0, std::ceil((stop - start) / h - 1e-9)));
  try {
    Instance in(fmu, "check");
    in.setup_experiment(start, stop);
    in.enter_initialization_mode();
    in.exit_initialization_mode();
    read(in, "after initialization", start);
    fmi2FMUstate s0 = nullptr;
    if (in.can_save_state()) s0 = in.save_state();
    std::vector<std::vector<double>> first;
    double t = start;
    for (int k = 0; k < steps; ++k) {
      double hk = std::min(h, stop - t);
      fmi2Status st = in.do_step(t, hk);
      if (st == fmi2Discard && in.terminate_requested()) {  // FMI 2.0 section 4.2.3: the FMU ends the run
        say('N', "the FMU ended the simulation at t = " + std::to_string(in.last_successful_time().value_or(t)) +
                     " (fmi2Discard with fmi2Terminated): a normal end after " + std::to_string(k) + " steps");
        steps = k;
        break;
      }
      if (st != fmi2OK && st != fmi2Warning) {
        std::string log;
        for (const auto& l : in.recent_log()) log += "\n  " + l;
        say('E', "fmi2DoStep(t = " + std::to_string(t) + ", h = " + std::to_string(hk) + ") returned " + to_string(st) + log);
        return;
      }
      t += hk;
      first.push_back(read(in, "after a step", t));
    }
    say('N', "short run: " + std::to_string(steps) + " steps from " + std::to_string(start) + " to " + std::to_string(t) + " s");
    auto replay = [&](fmi2FMUstate from, const std::string& how) {
      in.restore_state(from);
      double tt = start;
      for (int k = 0; k < steps; ++k) {
        double hk = std::min(h, stop - tt);
        fmi2Status st = in.do_step(tt, hk);
        if (st != fmi2OK && st != fmi2Warning) {
          say('E', how + ": fmi2DoStep returned " + to_string(st) + " at t = " + std::to_string(tt));
          return;
        }
        tt += hk;
        const std::vector<double> now = read(in, "after a step", tt);
        std::string which;
        for (std::size_t i = 0; i < outs.size(); ++i)
          if (compared[i] && now[i] != first[k][i])
            which += " " + outs[i]->name + " (" + std::to_string(first[k][i]) + " -> " + std::to_string(now[i]) + ")";
        if (!which.empty()) {
          say('E', how + ": the run differs from the first one at t = " + std::to_string(tt) + " in" + which);
          return;
        }
      }
      say('N', how + ": reproduces the run");
    };
    if (s0) {
      replay(s0, "canGetAndSetFMUstate (fmi2SetFMUstate)");
      if (fmu->caps().can_serialize_fmu_state) {
        auto bytes = in.serialize_state(s0);
        fmi2FMUstate s1 = in.deserialize_state(bytes);
        replay(s1, "canSerializeFMUstate (" + std::to_string(bytes.size()) + " bytes, deserialized)");
        in.free_state(s1);
      }
      in.free_state(s0);
    }
    in.terminate();
    in.reset();
    in.setup_experiment(start, stop);
    in.enter_initialization_mode();
    in.exit_initialization_mode();
    read(in, "after fmi2Reset and a new initialization", start);
    in.terminate();
    say('N', "fmi2Reset: a second initialization works");
  } catch (const std::exception& e) {
    say('E', std::string("short run: ") + e.what());
  }
}

// In the checker's child: loads the FMU isolated, checks what its library says about itself and,
// when `run`, makes the short run. Ends with "D" so that the parent can tell a finished check from
// a process that ended early.
void load_and_run(const fs::path& root, const std::string& name, const CheckOptions& o, bool run, int fd) {
  auto say = [fd](char kind, const std::string& msg) {
    std::string line = std::string(1, kind) + " " + msg;
    for (auto& ch : line)
      if (ch == '\n') ch = '\x1f';
    line += '\n';
    if (::write(fd, line.data(), line.size()) < 0) {}
  };
  {
    std::shared_ptr<Fmu> fmu;
    try {
      LoadOptions isolated;
      isolated.isolated = true;
      isolated.call_timeout_seconds = o.timeout_seconds;
      fmu = Fmu::load_extracted(root, name, isolated);
    } catch (const std::exception& e) {
      if (run) say('e', e.what());  // otherwise the rule violations are already listed
      say('D', "");
      return;
    }
    if (std::string(fmu->api().getVersion()) != "2.0")
      say('e', name + ": fmi2GetVersion returns \"" + fmu->api().getVersion() + "\", not \"2.0\"");
    if (std::string(fmu->api().getTypesPlatform()) != "default")
      say('e', name + ": fmi2GetTypesPlatform returns \"" + fmu->api().getTypesPlatform() + "\", not \"default\"");
    if (run && o.run) short_run(fmu, o, fd);
  }  // the FMU's process ends here
  say('D', "");
}

}  // namespace

CheckReport check_fmu(const fs::path& file, const CheckOptions& o) {
  CheckReport r;
  const std::string name = file.string();
  TempDir dir("dieselmpc-check-");
  try {
    extract_archive(file, dir.path(), o.limits);
  } catch (const std::exception& e) {
    r.errors.push_back(e.what());
    return r;
  }
  r.notes.push_back("archive: extracted safely");
  const fs::path mdp = dir.path() / "modelDescription.xml";
  const std::string mdname = name + "!/modelDescription.xml";
  if (!fs::exists(mdp)) {
    r.errors.push_back(name + ": no modelDescription.xml at the root of the archive");
    return r;
  }
  // Schema.
  const fs::path xsd = o.schema_dir / "fmi2ModelDescription.xsd";
  if (!o.schema_dir.empty() && fs::exists(xsd)) {
    try {
      auto errs = dieselmpc::md::validate_against_schema(mdp, xsd);
      for (auto& e : errs) {
        auto pos = e.find("modelDescription.xml");
        r.errors.push_back(mdname + (pos == std::string::npos ? ": " + e : e.substr(pos + 20)) + " [schema]");
      }
      if (errs.empty()) r.notes.push_back("schema: valid against " + xsd.string());
    } catch (const std::exception& e) {
      r.errors.push_back(std::string(e.what()) + " [schema]");
    }
  } else {
    r.warnings.push_back("schema: NOT validated against the official FMI 2.0 schema (" +
                         (o.schema_dir.empty() ? (o.schema_searched.empty() ? std::string("no schema folder given") : o.schema_searched)
                                               : xsd.string() + " not found") + ")");
  }
  // Parse + semantics.
  ModelDescription md;
  try {
    md = parse_model_description(mdp);
  } catch (const std::exception& e) {
    std::string m = e.what();
    auto pos = m.find(mdp.string());
    if (pos == 0) m = mdname + m.substr(mdp.string().size());
    r.errors.push_back(m);
    return r;
  }
  auto problems = dieselmpc::md::check_semantics(md);
  std::size_t n_err = 0;
  for (const auto& p : problems) {
    (p.severity == dieselmpc::md::Finding::Severity::error ? r.errors : r.warnings).push_back(dieselmpc::md::format_finding(mdname, p));
    n_err += p.severity == dieselmpc::md::Finding::Severity::error;
  }
  if (n_err == 0) r.notes.push_back("FMI 2.0 rules: " + std::to_string(md.variables.size()) + " variables checked");
  if (!md.co_simulation) return r;
  // Binary and exported symbols.
  const std::string id = md.co_simulation->model_identifier;
  // The identifier names a file: refuse it (already reported by the rule) before it becomes a path,
  // so "../../usr/lib/libc.so.6"-style identifiers never reach outside the unpacked archive.
  if (!dieselmpc::md::is_c_identifier(id)) return r;
  const fs::path so = dir.path() / "binaries" / "linux64" / (id + ".so");
  if (!fs::exists(so)) {
    r.errors.push_back(name + ": binaries/linux64/" + id + ".so not found (modelIdentifier=\"" + id + "\")");
    return r;
  }
  try {
    auto syms = exported_symbols(so);
    std::set<std::string> have(syms.begin(), syms.end());
    std::set<std::string> standard(fmi2_cs_function_names().begin(), fmi2_cs_function_names().end());
    std::string missing, extra;
    int n_extra = 0;
    for (const auto& f : fmi2_cs_function_names())
      if (!have.count(f)) missing += (missing.empty() ? "" : ", ") + f;
    static const std::set<std::string> me{"fmi2GetTypesPlatform", "fmi2SetTime", "fmi2EnterEventMode", "fmi2NewDiscreteStates",
                                          "fmi2EnterContinuousTimeMode", "fmi2CompletedIntegratorStep", "fmi2SetContinuousStates",
                                          "fmi2GetDerivatives", "fmi2GetEventIndicators", "fmi2GetContinuousStates",
                                          "fmi2GetNominalsOfContinuousStates"};
    for (const auto& s : syms)
      if (!standard.count(s) && !me.count(s) && s.rfind("_", 0) != 0) {
        if (n_extra++ < 8) extra += (extra.empty() ? "" : ", ") + s;
      }
    if (!missing.empty())
      r.errors.push_back(name + ": binaries/linux64/" + id + ".so does not export mandatory function(s): " + missing);
    if (n_extra > 0)
      r.warnings.push_back(name + ": binaries/linux64/" + id + ".so exports " + std::to_string(n_extra) +
                           " symbol(s) besides the FMI functions (" + extra + (n_extra > 8 ? ", ..." : "") +
                           "); they can clash between FMUs, hide them");
    if (missing.empty()) r.notes.push_back("binary: all 34 Co-Simulation functions exported");
  } catch (const std::exception& e) {
    r.errors.push_back(e.what());
    return r;
  }
  if (o.run && n_err > 0) r.notes.push_back("short run: skipped (fix the model description first)");
  // Loading (dlopen runs the library's constructors) and the short run happen in a child process,
  // and the FMU's code in a grandchild (isolated mode, the --timeout as per-call limit), so that a
  // crash, hang or exit anywhere in the FMU is reported, naming the call, instead of ending `check`.
  int fds[2];
  if (::pipe(fds) != 0) {
    r.errors.push_back("cannot create a pipe for the short run");
    return r;
  }
  std::fflush(nullptr);
  pid_t pid = ::fork();
  if (pid == 0) {
    ::close(fds[0]);
    load_and_run(dir.path(), name, o, n_err == 0, fds[1]);
    ::close(fds[1]);
    ::_exit(0);
  }
  ::close(fds[1]);
  std::string buf;
  // A grace beyond the per-call limit, so that the isolated call's own message (naming it) wins.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(o.timeout_seconds + 10);
  bool timed_out = false;
  for (;;) {
    auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now()).count();
    if (left <= 0) { timed_out = true; break; }
    pollfd p{fds[0], POLLIN, 0};
    int pr = ::poll(&p, 1, static_cast<int>(std::min<long long>(left, 1000)));
    if (pr < 0 && errno == EINTR) continue;
    if (pr <= 0) continue;
    char chunk[4096];
    ssize_t n = ::read(fds[0], chunk, sizeof chunk);
    if (n <= 0) break;
    buf.append(chunk, static_cast<std::size_t>(n));
  }
  ::close(fds[0]);
  if (timed_out) ::kill(pid, SIGKILL);
  int status = 0;
  ::waitpid(pid, &status, 0);
  bool finished = false;
  std::istringstream lines(buf);
  std::string line;
  while (std::getline(lines, line)) {
    if (line.size() < 2) continue;
    for (auto& ch : line)
      if (ch == '\x1f') ch = '\n';
    if (line[0] == 'D') { finished = true; continue; }
    std::string msg = line[0] == 'e' ? line.substr(2) : name + ": " + line.substr(2);  // 'e': already names the file
    (line[0] == 'E' || line[0] == 'e' ? r.errors : line[0] == 'W' ? r.warnings : r.notes).push_back(msg);
  }
  if (timed_out)
    r.errors.push_back(name + ": the short run did not finish within " + std::to_string(o.timeout_seconds) + " s (hang?)");
  else if (WIFSIGNALED(status))
    r.errors.push_back(name + ": the FMU crashed during the short run (signal " + std::to_string(WTERMSIG(status)) + ", " +
                       strsignal(WTERMSIG(status)) + ")");
  else if (!finished)
    r.errors.push_back(name + ": the short run ended early (the checker's process exited with status " +
                       std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) + "): not passed");
  return r;
}

}  // namespace dieselmpc::check
