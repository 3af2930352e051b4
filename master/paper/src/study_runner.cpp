#include "dieselmpc/paper/study_runner.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <mutex>
#include <thread>

#include "dieselmpc/common/cpu_time.hpp"

namespace dieselmpc::paper {

const RunOutcome* StudyRun::find(study::Scenario s, study::Tuning t) const {
  for (const auto& r : runs)
    if (r.scenario == s && r.tuning == t) return &r;
  return nullptr;
}

StudyRun run_study(const StudyPlan& plan, std::FILE* progress) {
  const auto t0 = std::chrono::steady_clock::now();
  const double cpu0 = process_cpu_seconds(), load0 = load_average_1min();
  struct Job {
    study::Scenario s;
    study::Tuning t;
    double simulated_s;
  };
  std::vector<Job> jobs;
  for (const auto& sc : plan.scenarios)
    for (const auto& tf : plan.tunings) jobs.push_back({sc.scenario, tf.tuning, sc.stop_s});
  // Longest first, so that the last runs to start are short ones and the cores finish together.
  std::vector<std::size_t> order(jobs.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return jobs[a].simulated_s > jobs[b].simulated_s; });

  StudyRun out;
  out.jobs = plan.options.jobs ? plan.options.jobs : std::max(1u, std::thread::hardware_concurrency());
  out.jobs = std::min<unsigned>(out.jobs, static_cast<unsigned>(std::max<std::size_t>(1, jobs.size())));
  out.runs.resize(jobs.size());
  std::mutex print_mutex;
  const ProgressSink say = [&](const std::string& line) {
    if (!progress) return;
    std::lock_guard<std::mutex> lock(print_mutex);
    std::fprintf(progress, "%s\n", line.c_str());
    std::fflush(progress);
  };
  std::atomic<std::size_t> next{0}, done{0};
  const std::string total = std::to_string(jobs.size());
  auto worker = [&] {
    for (std::size_t k; (k = next.fetch_add(1)) < order.size();) {
      const Job& j = jobs[order[k]];
      const std::string name = std::string(file_key(j.s)) + " " + std::string(file_key(j.t));
      char line[512];
      std::snprintf(line, sizeof line, "%s: started (%.0f s to simulate)", name.c_str(), j.simulated_s);
      say(line);
      RunOutcome r;
      try {
        r = run_one(plan, j.s, j.t, say);
      } catch (const std::exception& e) {  // run_one reports run failures itself; this is e.g. out of memory
        r.scenario = j.s;
        r.tuning = j.t;
        r.error = e.what();
      }
      const std::size_t d = done.fetch_add(1) + 1;
      if (r.ok)
        std::snprintf(line, sizeof line, "[%zu/%s] ok     %s: %.0f s in %.1f s wall (real-time factor %.0f), %zu rows",
                      d, total.c_str(), name.c_str(), r.summary.end_time - r.summary.start_time, r.summary.wall_seconds,
                      r.summary.real_time_factor, r.rows);
      else
        std::snprintf(line, sizeof line, "[%zu/%s] FAILED %s after %.1f s wall (%zu rows kept in %s): %s", d, total.c_str(),
                      name.c_str(), r.summary.wall_seconds, r.rows, r.csv.filename().c_str(), r.error.c_str());
      say(line);
      out.runs[order[k]] = std::move(r);
    }
  };
  std::vector<std::thread> threads;
  for (unsigned i = 1; i < out.jobs; ++i) threads.emplace_back(worker);
  worker();
  for (auto& th : threads) th.join();
  out.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  out.cpu_s = process_cpu_seconds() - cpu0;
  out.load_start = load0;
  out.load_end = load_average_1min();
  return out;
}

}  // namespace dieselmpc::paper
