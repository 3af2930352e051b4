#include "engine.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <ctime>
#include <mutex>
#include <thread>
#include <unistd.h>

namespace fs = std::filesystem;

namespace dieselmpc::sweep {

namespace {

double thread_cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

std::string host_name() {
  char b[256] = {};
  if (gethostname(b, sizeof b - 1) != 0) return "?";
  return b;
}

study::Tuning label_tuning(const std::string& t) {
  return t == "sweep" ? study::Tuning::Baseline : paper::parse_tunings(t).front();
}

}  // namespace

std::vector<std::string> pending_runs(const Sweep& sw, const fs::path& dir, std::vector<std::string>* skipped_why) {
  ManifestHeader m;
  m.spec_hash = sw.spec_hash;
  m.binary_hash = sw.binary_hash;
  for (const auto& r : sw.runs) m.ids.push_back(r.id);
  std::vector<std::string> out;
  for (const auto& st : scan(dir, m, sw.outputs)) {
    if (st.state == RunState::Done) continue;
    if (skipped_why && st.state != RunState::Missing)
      skipped_why->push_back(st.id + (st.state == RunState::Failed ? ": failed before, rerun: " : ": rerun: ") + st.why);
    out.push_back(st.id);
  }
  return out;
}

EngineReport run_in_process(const Sweep& sw, const fs::path& dir, const std::vector<std::string>& ids, unsigned jobs,
                            const std::string& engine, std::FILE* progress) {
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<const RunPoint*> runs;
  for (const auto& id : ids) {
    const RunPoint* r = sw.find(id);
    if (!r) throw SweepError("run " + id + " is not in the sweep of " + sw.spec.file.string());
    runs.push_back(r);
  }
  unsigned n = jobs ? jobs : std::max(1u, std::thread::hardware_concurrency());
  n = std::min<unsigned>(n, static_cast<unsigned>(std::max<std::size_t>(1, runs.size())));
  const std::string host = host_name();
  std::mutex mutex;
  EngineReport rep;
  const paper::ProgressSink say = [&](const std::string& line) {
    if (!progress) return;
    std::lock_guard<std::mutex> lock(mutex);
    std::fprintf(progress, "%s\n", line.c_str());
    std::fflush(progress);
  };
  std::atomic<std::size_t> next{0}, done{0};
  auto worker = [&] {
    for (std::size_t k; (k = next.fetch_add(1)) < runs.size();) {
      const RunPoint& p = *runs[k];
      paper::RunSetup setup;
      setup.label = p.id;
      setup.parameters = sw.parameters(p);
      // The KPIs come from the rows run_one keeps in memory; the CSV is written only to be kept.
      if (sw.spec.keep_series) setup.csv = series_scratch_file(dir, p.id);
      RunResultFile res;
      res.id = p.id;
      res.spec_hash = sw.spec_hash;
      res.binary_hash = sw.binary_hash;
      res.scenario = p.scenario;
      res.tuning = p.tuning;
      res.seed = p.seed;
      res.point = p.point;
      res.parameters = setup.parameters;
      res.host = host;
      res.engine = engine;
      const auto w0 = std::chrono::steady_clock::now();
      const double c0 = thread_cpu_s();
      try {
        paper::RunOutcome o = paper::run_one(sw.plan, scenario_of(p.scenario), label_tuning(p.tuning), setup, say);
        if (o.ok && o.result) {
          const auto all = named_kpis(*o.result);
          for (const auto& name : sw.outputs)
            for (const auto& v : all)
              if (v.name == name) res.kpis.push_back(v);
          res.ok = res.kpis.size() == sw.outputs.size();
          if (!res.ok) res.error = "the run finished but not every output KPI could be computed";
        } else {
          res.error = o.error.empty() ? "the run gave no KPIs" : o.error;
          for (const auto& l : o.fmu_log) res.error += "\n" + l;
        }
      } catch (const std::exception& e) {
        res.error = e.what();
      }
      res.cpu_s = thread_cpu_s() - c0;
      res.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
      std::error_code ec;
      if (!setup.csv.empty() && !res.ok) fs::remove(setup.csv, ec);
      std::string line;
      try {
        write_result(dir, res);
      } catch (const std::exception& e) {
        res.ok = false;
        res.error = std::string("result not written: ") + e.what();
      }
      const std::size_t d = done.fetch_add(1) + 1;
      char head[96];
      std::snprintf(head, sizeof head, "[%zu/%zu] ", d, runs.size());
      {
        std::lock_guard<std::mutex> lock(mutex);
        if (res.ok) ++rep.ok;
        else {
          ++rep.failed;
          rep.failures.push_back(p.id + ": " + res.error);
        }
      }
      char tail[96];
      std::snprintf(tail, sizeof tail, " in %.2f s wall, %.2f s CPU", res.wall_s, res.cpu_s);
      say(std::string(head) + (res.ok ? "ok     " : "FAILED ") + p.id + tail + (res.ok ? "" : ": " + res.error));
    }
  };
  std::vector<std::thread> threads;
  for (unsigned i = 1; i < n; ++i) threads.emplace_back(worker);
  worker();
  for (auto& t : threads) t.join();
  rep.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return rep;
}

}  // namespace dieselmpc::sweep
