// Solve times of the EMPC and airpath QPs in a closed loop over the first 300 s of the WHTC on the
// synthetic LPV engine (tests/hierarchicalmpc/synthetic_lpv), and the bare 40-variable EMPC QP.
// Counters: median, p99 and max per-sample thread CPU time (condensing + QP) in microseconds, mean
// iterations.
#include <benchmark/benchmark.h>
#include "dieselmpc/test_paths.hpp"

#include <sys/resource.h>
#if __has_include(<valgrind/callgrind.h>)
#include <valgrind/callgrind.h>
#define DMPC_HAVE_CALLGRIND 1
#endif

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "dieselmpc/hierarchicalmpc/hierarchical_controller.hpp"
#include "dieselmpc/hierarchicalmpc/reference/qp_reference.hpp"
#include "dieselmpc/hierarchicalmpc/reference/synthetic_lpv.hpp"

namespace hm = dieselmpc::hierarchicalmpc;

namespace {

struct CyclePoint {
  double speed_pct, torque_pct;
};

// WHTC at 1 Hz from the shared folder; a synthetic tip-in/tip-out profile if it is absent.
std::vector<CyclePoint> load_cycle() {
  std::vector<CyclePoint> c{{0, 0}};
  std::ifstream in(std::string(DMPC_TEST_SHARED_DIR) + "/cycles/whtc.csv");
  std::string line;
  std::getline(in, line);
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string t, n, m, mot;
    std::getline(ss, t, ',');
    std::getline(ss, n, ',');
    std::getline(ss, m, ',');
    std::getline(ss, mot, ',');
    c.push_back({std::stod(n), m.empty() ? 0.0 : std::stod(m)});
  }
  if (c.size() < 10)
    for (int k = 0; k < 1800; ++k) c.push_back({40.0 + 30.0 * std::sin(0.05 * k), (k / 20) % 2 ? 80.0 : 20.0});
  return c;
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * (v.size() - 1) + 0.5))];
}

// Thread CPU time: the machine running the benchmarks is shared, wall time would count other jobs.
double cpu_us() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e6 + ts.tv_nsec * 1e-3;
}

// Per-thread minor/major page faults and voluntary/involuntary context switches (getrusage RUSAGE_THREAD):
// a sample whose CPU time includes a fault or a preemption is not the solver's cost alone.
struct ThreadEvents {
  long minflt = 0, majflt = 0, nvcsw = 0, nivcsw = 0;
};
ThreadEvents thread_events() {
  rusage u{};
  getrusage(RUSAGE_THREAD, &u);
  return {u.ru_minflt, u.ru_majflt, u.ru_nvcsw, u.ru_nivcsw};
}

// Diagnostics of the EMPC samples, off by default (the timed loop then reads no extra clocks):
// DMPC_BENCH_SAMPLES_CSV=path writes one row per EMPC sample of the first benchmark run (time, iterations, the
// active-set phase's equality QPs, whether it returned the point, the soot limit's re-solve, faults and context
// switches during the sample); DMPC_BENCH_CALLGRIND_SAMPLES=k1,k2,... (under valgrind --tool=callgrind
// --collect-atstart=no) collects instructions over those EMPC samples only and dumps each as its own part, so a
// slow sample's instruction count can be set beside a median one's (load-independent: the loop is deterministic).
std::set<int> callgrind_samples() {
  std::set<int> out;
  if (const char* e = std::getenv("DMPC_BENCH_CALLGRIND_SAMPLES"))
    for (const char* c = e; *c;) {
      char* end = nullptr;
      const long k = std::strtol(c, &end, 10);
      if (end == c) break;
      out.insert(static_cast<int>(k));
      c = *end ? end + 1 : end;
    }
  return out;
}

// The controller's two loops as HierarchicalController schedules them (EMPC every second airpath sample),
// each timed on its own. Synthetic engine: N_e 800…2400 rpm over 0…100 % speed, w_inj 10…130 mg over
// 0…100 % torque; airpath and emissions plants with gain and offset mismatch.
void BM_HierarchyWhtc(benchmark::State& state) {
  const hm::LpvTable table = hm::reference::synthetic_table();
  static const std::vector<CyclePoint> cycle = load_cycle();  // benchmark program only, read once
  hm::EmpcParameters pe;
  pe.horizon = static_cast<int>(state.range(0));
  pe.eta = 5e-3;
  pe.soot_limit_enabled = true;
  pe.soot_max_pct = 4.0;
  hm::AirpathMpcParameters pa;
  pa.horizon = static_cast<int>(state.range(1));
  pe.warm_start = pa.warm_start = state.range(2) != 0;
  const double duration_s = 300.0, h = pa.sample_time_s;
  std::vector<double> te, ta;
  double it_e = 0, it_a = 0, fallbacks = 0;
  const char* samples_csv = std::getenv("DMPC_BENCH_SAMPLES_CSV");
  std::FILE* csv = samples_csv ? std::fopen(samples_csv, "w") : nullptr;
  if (csv)
    std::fprintf(csv, "sample,t_s,cpu_us,iterations,last_solve_iterations,active_set_solves,active_set_returned,"
                      "resolved,warm_started,minflt,majflt,nvcsw,nivcsw\n");
  const std::set<int> cg_samples = callgrind_samples();
  for (auto _ : state) {
    hm::Empc empc(pe);
    hm::AirpathMpc airpath(pa);
    Eigen::Matrix2d gain;
    gain << 0.85, 0.05, -0.05, 1.15;
    hm::reference::AirpathPlant air{&table, gain, Eigen::Vector2d(0.2, -0.05)};
    hm::reference::EmissionsPlant emis{&table, 1.1, Eigen::Vector2d(2.0, 0.0)};
    air.z = table.airpath_at(800, 10).z_ss;
    emis.x = table.emissions_at(800, 10).x_ss;
    te.clear();
    ta.clear();
    it_e = it_a = fallbacks = 0;
    hm::EmpcOutput e;
    for (int k = 0; k * h < duration_s; ++k) {
      const double t = k * h;
      const std::size_t i = std::min(cycle.size() - 2, static_cast<std::size_t>(t));
      const double f = t - double(i);
      const double n = (1 - f) * cycle[i].speed_pct + f * cycle[i + 1].speed_pct;
      const double m = (1 - f) * cycle[i].torque_pct + f * cycle[i + 1].torque_pct;
      const double N_e = 800 + 16.0 * std::clamp(n, 0.0, 100.0);
      const double w = 10 + 1.2 * std::clamp(m, 0.0, 100.0);
      if (k % 2 == 0) {
        const hm::EmpcInput in{N_e, w, hm::reference::synthetic_p_im_kPa(N_e, w), hm::reference::synthetic_chi_egr_pct(N_e, w),
                               emis.x[0], emis.x[1]};
        const int sample = static_cast<int>(te.size());
        const bool cg = cg_samples.count(sample) > 0;
        const ThreadEvents ev0 = csv ? thread_events() : ThreadEvents{};
#ifdef DMPC_HAVE_CALLGRIND
        if (cg) CALLGRIND_TOGGLE_COLLECT;
#endif
        const double c0 = cpu_us();
        e = empc.step(table, in);
        te.push_back(cpu_us() - c0);
#ifdef DMPC_HAVE_CALLGRIND
        if (cg) {
          CALLGRIND_TOGGLE_COLLECT;
          char name[64];
          std::snprintf(name, sizeof name, "empc sample %d", sample);
          CALLGRIND_DUMP_STATS_AT(name);
        }
#endif
        if (csv) {
          const ThreadEvents ev1 = thread_events();
          const hm::QpResult& r = empc.solver().result();
          std::fprintf(csv, "%d,%.2f,%.3f,%d,%d,%d,%d,%d,%d,%ld,%ld,%ld,%ld\n", sample, t, te.back(), e.iterations,
                       r.iterations, r.active_set_solves, r.active_set ? 1 : 0, e.iterations != r.iterations ? 1 : 0,
                       r.warm_started ? 1 : 0, ev1.minflt - ev0.minflt, ev1.majflt - ev0.majflt,
                       ev1.nvcsw - ev0.nvcsw, ev1.nivcsw - ev0.nivcsw);
        }
        it_e += e.iterations;
        fallbacks += e.fallback;
      }
      e.w_inj_adj_mg = std::min(e.w_inj_adj_mg, w);
      const hm::AirpathInput ai{N_e, e.w_inj_adj_mg, e.p_im_adj_kPa, e.chi_egr_adj_pct, air.z[0], air.z[1]};
      const double c0 = cpu_us();
      const hm::AirpathOutput a = airpath.step(table, ai);
      ta.push_back(cpu_us() - c0);
      it_a += a.ff_iterations + a.fb_iterations;
      fallbacks += a.ff_fallback || a.fb_fallback;
      air.step(N_e, e.w_inj_adj_mg, Eigen::Vector2d(a.u_egr_pct, a.u_vgt_pct));
      if (k % 2 == 1) emis.step(N_e, Eigen::Vector3d(air.z[0], air.z[1], e.w_inj_adj_mg));
    }
    if (csv) {
      std::fclose(csv);
      csv = nullptr;
    }
  }
  state.counters["empc_median_us"] = percentile(te, 0.5);
  state.counters["empc_p99_us"] = percentile(te, 0.99);
  state.counters["empc_p999_us"] = percentile(te, 0.999);
  state.counters["empc_max_us"] = percentile(te, 1.0);
  state.counters["empc_iter"] = te.empty() ? 0 : it_e / te.size();
  state.counters["air_median_us"] = percentile(ta, 0.5);
  state.counters["air_p99_us"] = percentile(ta, 0.99);
  state.counters["air_p999_us"] = percentile(ta, 0.999);
  state.counters["air_max_us"] = percentile(ta, 1.0);
  state.counters["air_iter"] = ta.empty() ? 0 : it_a / ta.size();  // FF + FB per sample
  state.counters["fallbacks"] = fallbacks;
}
// Args: EMPC horizon, airpath horizon, warm start.
BENCHMARK(BM_HierarchyWhtc)
    ->Args({10, 10, 1})
    ->Args({10, 10, 0})
    ->Args({5, 10, 1})
    ->Args({20, 10, 1})
    ->Args({40, 10, 1})
    ->Args({10, 5, 1})
    ->Args({10, 20, 1})
    ->Args({10, 40, 1})
    ->Iterations(1)
    ->Unit(benchmark::kMillisecond);

// The bare EMPC QP (40 variables, 40 two-sided rows at N = 10), cold solve, built once.
void BM_EmpcQp(benchmark::State& state) {
  const hm::LpvTable table = hm::reference::synthetic_table();
  hm::EmpcParameters p;
  p.horizon = static_cast<int>(state.range(0));
  p.soot_limit_enabled = true;
  p.soot_max_pct = 3.0;
  p.eta = 5e-3;
  hm::Empc empc(p);
  hm::EmpcInput in{1500, 60, hm::reference::synthetic_p_im_kPa(1500, 60), hm::reference::synthetic_chi_egr_pct(1500, 60), 950, 3.2};
  const hm::QpProblem qp = empc.build(table, in);
  hm::QpSolver solver;
  int iterations = 0;
  for (auto _ : state) {
    const auto& r = solver.solve(qp);
    iterations = r.iterations;
    benchmark::DoNotOptimize(r.objective);
  }
  state.counters["iterations"] = iterations;
  state.counters["variables"] = qp.num_variables();
}
BENCHMARK(BM_EmpcQp)->Arg(5)->Arg(10)->Arg(20)->Arg(40)->Unit(benchmark::kMicrosecond);

// The same QP with NLopt's SLSQP from z = 0 (the second solver of the tests), for comparison.
// objective_gap: SLSQP's objective minus the IPM's (≥ 0 up to SLSQP's tolerance).
void BM_EmpcQpNloptSlsqp(benchmark::State& state) {
  const hm::LpvTable table = hm::reference::synthetic_table();
  hm::EmpcParameters p;
  p.horizon = static_cast<int>(state.range(0));
  p.soot_limit_enabled = true;
  p.soot_max_pct = 3.0;
  p.eta = 5e-3;
  hm::Empc empc(p);
  hm::EmpcInput in{1500, 60, hm::reference::synthetic_p_im_kPa(1500, 60), hm::reference::synthetic_chi_egr_pct(1500, 60), 950, 3.2};
  const hm::QpProblem qp = empc.build(table, in);
  hm::QpSolver ipm;
  ipm.solve(qp);
  double gap = 0;
  for (auto _ : state) {
    const auto x = hm::reference::nlopt_qp(qp, Eigen::VectorXd::Zero(qp.num_variables()));
    gap = x ? qp.objective(*x) - ipm.result().objective : std::nan("");
  }
  state.counters["objective_gap"] = gap;
  state.counters["variables"] = qp.num_variables();
}
BENCHMARK(BM_EmpcQpNloptSlsqp)->Arg(5)->Arg(10)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
