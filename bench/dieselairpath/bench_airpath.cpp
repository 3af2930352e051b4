// DieselAirpath benchmarks. Run: dmpc_airpath_bench [--benchmark_filter=Whtc]
//  - BM_WhtcOpenLoop: 1800 s WHTC-like open-loop run at 10 ms communication steps. Speed: normalized WHTC
//    speed mapped linearly onto 600..1900 rpm (until the calibrated full-load curve exists); fuel: the torque
//    column scaled onto 1..250 mg (motoring records: 1 mg); records interpolated linearly; EGR 30 %, VGT 60 %.
//    Counters: real-time factor, CVODE steps, RHS evaluations (incl. those of the difference Jacobian),
//    Jacobian evaluations, error-test and nonlinear-convergence failures, re-initialisations.
//  - BM_ClosedLoopReplay: the plant alone on the commands of a recorded closed-loop run (a run CSV of
//    `dieselmpc paper`, path in DMPC_CLOSED_LOOP_CSV; columns time, N_e, mpc.w_inj_adj, mpc.u_egr, mpc.u_vgt),
//    stepped as the master steps it: every communication step a new command. Arguments: -log10(rtol)
//    (absolute tolerances scaled alike, options_for_tolerance), the restart policy (keep_history 0: a
//    CVODE restart at every step; 1: history kept across smooth command changes) and the Jacobian
//    (exact_o2_jacobian 0: CVODE's difference quotients; 1: exact oxygen columns, the default). The time is the plant's
//    alone (its steps, keeping each point's state and delayed command); counters also give the largest p_im and
//    chi_egr error against the rtol 1e-11 run with a restart at every step (the tolerance study), on the outputs
//    as the FMU publishes them, evaluated outside the timing.
//  - BM_SteadyState: one steady-state solve from the generic guess (what calibrate calls).
//  - BM_Evaluate: one model evaluation (right-hand side with the temperature fixed point).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "dieselmpc/test_paths.hpp"
#include "dieselmpc/dieselairpath/simulator.hpp"
#include "dieselmpc/dieselairpath/steady_state.hpp"

using namespace dieselmpc::airpath;

namespace {

const Parameters& params() {
  static const Parameters p = load_parameters(DMPC_TEST_RESOURCES_DIR "/dieselairpath/engine_parameters.txt");
  return p;
}

struct Record {
  double t_s, speed_pct, torque_pct;
  bool motoring;
};

std::vector<Record> load_whtc() {
  const std::string path = std::string(DMPC_TEST_SHARED_DIR) + "/cycles/whtc.csv";
  std::ifstream f(path);
  if (!f) throw std::runtime_error("cannot open " + path);
  std::vector<Record> r{{0, 0, 0, false}};  // the cycle starts at idle at t = 0
  std::string line;
  std::getline(f, line);  // header
  int line_no = 1;
  while (std::getline(f, line)) {
    ++line_no;
    std::stringstream ss(line);
    std::string c[4];
    for (auto& x : c) std::getline(ss, x, ',');
    try {
      r.push_back({std::stod(c[0]), std::stod(c[1]), c[2].empty() ? 0.0 : std::stod(c[2]), c[3] == "1"});
    } catch (const std::exception&) {
      throw std::runtime_error(path + ":" + std::to_string(line_no) + ": malformed record");
    }
  }
  return r;
}

Inputs whtc_inputs(const std::vector<Record>& rec, double t) {
  const std::size_t i = std::min(static_cast<std::size_t>(t), rec.size() - 2);
  const double w = std::clamp(t - rec[i].t_s, 0.0, 1.0);
  auto speed = [](const Record& r) { return 600.0 + (1900.0 - 600.0) * r.speed_pct / 100.0; };
  auto fuel = [](const Record& r) { return r.motoring ? 1.0 : 1.0 + 249.0 * std::clamp(r.torque_pct, 0.0, 100.0) / 100.0; };
  return Inputs{(1 - w) * speed(rec[i]) + w * speed(rec[i + 1]), (1 - w) * fuel(rec[i]) + w * fuel(rec[i + 1]), 30.0, 60.0};
}

// CVODE's work over a run as counters (both plant benchmarks report the same ones).
void solver_counters(benchmark::State& state, const SolverStatistics& s) {
  state.counters["cvode_steps"] = static_cast<double>(s.steps);
  state.counters["rhs_evals"] = static_cast<double>(s.rhs_evals);
  state.counters["rhs_evals_jac"] = static_cast<double>(s.rhs_evals_jacobian);
  state.counters["jac_evals"] = static_cast<double>(s.jacobian_evals);
  state.counters["lin_setups"] = static_cast<double>(s.linear_setups);
  state.counters["err_test_fails"] = static_cast<double>(s.error_test_failures);
  state.counters["nonlin_fails"] = static_cast<double>(s.nonlinear_conv_failures);
  state.counters["reinits"] = static_cast<double>(s.reinits);
  state.counters["continued"] = static_cast<double>(s.continued);
}

void BM_WhtcOpenLoop(benchmark::State& state) {
  const std::vector<Record> rec = load_whtc();
  const double h = 0.01;
  const int n = static_cast<int>(1800.0 / h + 0.5);
  for (auto _ : state) {
    SimulatorOptions o;
    o.rtol = state.range(0) == 0 ? 1e-8 : 1e-6;
    Simulator sim(params(), o);
    sim.initialize_at_steady_state(0, whtc_inputs(rec, 0));
    double p_im_max = 0, lambda_min = 1e9;
    const auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < n; ++k) {
      sim.step((k + 1) * h, whtc_inputs(rec, k * h));
      p_im_max = std::max(p_im_max, sim.state()[kPim]);
    }
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    lambda_min = sim.signals().lambda_O;
    state.counters["wall_s"] = wall;
    state.counters["real_time_factor"] = 1800.0 / wall;
    solver_counters(state, sim.statistics());
    state.counters["p_im_max_kPa"] = p_im_max * 1e-3;
    benchmark::DoNotOptimize(lambda_min);
  }
}
BENCHMARK(BM_WhtcOpenLoop)->Arg(0)->Arg(1)->ArgName("rtol_1e-8_or_1e-6")->Iterations(1)->Unit(benchmark::kSecond);

struct Replay {
  std::vector<double> t_s;
  std::vector<Inputs> u;
};

// The commands the plant received in a recorded closed-loop run (the row at t_k is the command for
// [t_k, t_k+1]).
const Replay& closed_loop_replay() {
  static const Replay r = [] {
    Replay out;
    const char* path = std::getenv("DMPC_CLOSED_LOOP_CSV");
    if (!path) return out;
    std::ifstream f(path);
    if (!f) throw std::runtime_error(std::string("cannot open ") + path);
    std::string line;
    std::vector<std::string> names;
    int col[5] = {-1, -1, -1, -1, -1};
    const char* wanted[5] = {"time", "N_e", "mpc.w_inj_adj", "mpc.u_egr", "mpc.u_vgt"};
    while (std::getline(f, line)) {
      if (line.empty() || line[0] == '#') continue;
      std::vector<std::string> cells;
      std::stringstream ss(line);
      for (std::string c; std::getline(ss, c, ',');) cells.push_back(c);
      if (names.empty()) {
        names = cells;
        for (int k = 0; k < 5; ++k)
          for (std::size_t i = 0; i < names.size(); ++i)
            if (names[i] == wanted[k]) col[k] = static_cast<int>(i);
        for (int k = 0; k < 5; ++k)
          if (col[k] < 0) throw std::runtime_error(std::string(path) + ": no column " + wanted[k]);
        continue;
      }
      if (cells.size() < names.size()) continue;
      try {
        const double t = std::stod(cells[col[0]]);
        out.t_s.push_back(t);
        out.u.push_back(Inputs{std::stod(cells[col[1]]), std::stod(cells[col[2]]), std::stod(cells[col[3]]),
                               std::stod(cells[col[4]])});
      } catch (const std::exception&) {
        continue;  // the unit row
      }
    }
    return out;
  }();
  return r;
}

// What the plant holds at one communication point: its state and the command its actuators see (after the
// transport delays), all its outputs depend on.
struct ReplayPoint {
  State x;
  Inputs delayed_u;
};

SimulatorOptions replay_options(double rtol, bool keep_history,
                                JacobianMethod jacobian = JacobianMethod::kExactOxygenColumns) {
  SimulatorOptions o = options_for_tolerance(rtol);  // rtol with the absolute tolerances scaled alike
  o.keep_history = keep_history;
  o.jacobian = jacobian;
  return o;
}

// The plant stepped through a replay (the part BM_ClosedLoopReplay times): every communication point's state and
// delayed command, kept for the outputs afterwards.
std::vector<ReplayPoint> replay_plant(const Replay& r, const SimulatorOptions& o, SolverStatistics* stats) {
  Simulator sim(params(), o);
  sim.initialize_at_steady_state(r.t_s[0], r.u[0]);
  std::vector<ReplayPoint> points;
  points.reserve(r.t_s.size() - 1);
  for (std::size_t k = 0; k + 1 < r.t_s.size(); ++k) {
    sim.step(r.t_s[k + 1], r.u[k]);
    points.push_back({sim.state(), sim.delayed_command()});
  }
  if (stats) *stats = sim.statistics();
  return points;
}

// p_im [kPa] and the EGR rate chi_egr [%] at every communication point of a replay at one rtol.
struct ReplayOutputs {
  std::vector<double> p_im_kPa, chi_egr_pct;
};

// The outputs as the FMU publishes them (Simulator::signals(): the model at the state and the delayed command;
// chi_egr = 100 W_egr / (W_egr + W_c)).
ReplayOutputs replay_outputs(const std::vector<ReplayPoint>& points, const SimulatorOptions& o) {
  const ModelOptions model{o.actuator_dynamics, o.temperature};
  ReplayOutputs out;
  Signals sig{};
  for (const ReplayPoint& q : points) {
    if (!evaluate(params(), model, q.x, q.delayed_u, nullptr, &sig))
      throw std::runtime_error("replay: the model is undefined at a communication point");
    out.p_im_kPa.push_back(sig.p_im_Pa * 1e-3);
    out.chi_egr_pct.push_back(100.0 * sig.W_egr / (sig.W_egr + sig.W_c));
  }
  return out;
}

// The tightest run of the study (rtol 1e-11, a restart at every step), once: the reference of the error
// counters.
const ReplayOutputs& tightest_replay(const Replay& r) {
  static const ReplayOutputs ref = [&] {
    const SimulatorOptions o = replay_options(1e-11, false);
    return replay_outputs(replay_plant(r, o, nullptr), o);
  }();
  return ref;
}

// Counters: CVODE work and, against the rtol 1e-11 run, the largest p_im and chi_egr error over the
// communication points (the tolerance study of issue 16 item 2; NOx follows these through the NN).
void BM_ClosedLoopReplay(benchmark::State& state) {
  const Replay& r = closed_loop_replay();
  if (r.t_s.size() < 2) {
    state.SkipWithError("set DMPC_CLOSED_LOOP_CSV to a run CSV of dieselmpc paper (runs/whtc_baseline.csv)");
    return;
  }
  // DMPC_CLOSED_LOOP_REFERENCE=0: no rtol 1e-11 reference run and no error counters (for callgrind, whose
  // instruction counts of the plant would otherwise be buried under the reference's).
  const char* want_reference = std::getenv("DMPC_CLOSED_LOOP_REFERENCE");
  const bool with_reference = !(want_reference && std::string(want_reference) == "0");
  static const ReplayOutputs no_reference;
  const ReplayOutputs& ref = with_reference ? tightest_replay(r) : no_reference;
  const SimulatorOptions o =
      replay_options(std::pow(10.0, -static_cast<double>(state.range(0))), state.range(1) != 0,
                     state.range(2) != 0 ? JacobianMethod::kExactOxygenColumns : JacobianMethod::kDifferenceQuotient);
  for (auto _ : state) {
    SolverStatistics s;
    const std::vector<ReplayPoint> points = replay_plant(r, o, &s);
    state.PauseTiming();  // the plant's figure: the outputs are evaluated outside it
    const ReplayOutputs got = replay_outputs(points, o);
    double p_im_sum = 0, p_im_err = 0, chi_err = 0;
    for (std::size_t k = 0; k < got.p_im_kPa.size(); ++k) {
      p_im_sum += got.p_im_kPa[k];
      if (!with_reference) continue;
      p_im_err = std::max(p_im_err, std::abs(got.p_im_kPa[k] - ref.p_im_kPa[k]));
      chi_err = std::max(chi_err, std::abs(got.chi_egr_pct[k] - ref.chi_egr_pct[k]));
    }
    if (with_reference) {
      state.counters["p_im_max_err_kPa"] = p_im_err;
      state.counters["chi_egr_max_err_pct"] = chi_err;
    }
    const double simulated = r.t_s.back() - r.t_s.front();
    state.counters["simulated_s"] = simulated;
    state.counters["comm_steps"] = static_cast<double>(r.t_s.size() - 1);
    solver_counters(state, s);
    state.counters["p_im_mean_kPa"] = p_im_sum / static_cast<double>(r.t_s.size() - 1);
    state.ResumeTiming();
  }
}
BENCHMARK(BM_ClosedLoopReplay)
    ->ArgsProduct({benchmark::CreateDenseRange(5, 10, 1), {0, 1}, {0, 1}})
    ->ArgNames({"neg_log10_rtol", "keep_history", "exact_o2_jacobian"})
    ->Iterations(1)
    ->Unit(benchmark::kSecond);

void BM_SteadyState(benchmark::State& state) {
  const Inputs pts[] = {{1500, 110, 80, 75}, {800, 200, 40, 30}, {2000, 20, 0, 100}, {650, 110, 0, 55}, {1200, 240, 100, 20}};
  std::size_t i = 0;
  long iterations = 0;
  for (auto _ : state) {
    const SteadyStateResult r = solve_steady_state(params(), pts[i++ % 5]);
    iterations += r.iterations;
    benchmark::DoNotOptimize(r.x);
  }
  state.counters["newton_iterations"] = benchmark::Counter(static_cast<double>(iterations), benchmark::Counter::kAvgIterations);
}
BENCHMARK(BM_SteadyState)->Unit(benchmark::kMicrosecond);

void BM_Evaluate(benchmark::State& state) {
  const SteadyStateResult ss = solve_steady_state(params(), Inputs{1500, 110, 80, 75});
  State dx;
  for (auto _ : state) {
    benchmark::DoNotOptimize(evaluate(params(), ModelOptions{}, ss.x, Inputs{1500, 110, 80, 75}, &dx, nullptr));
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_Evaluate)->Unit(benchmark::kNanosecond);

}  // namespace

BENCHMARK_MAIN();
