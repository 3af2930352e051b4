#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <memory>
#include <thread>

#include "dieselmpc/algorithm/execution.hpp"
#include "dieselmpc/common/cpu_time.hpp"
#include "dieselmpc/csv/csv_table.hpp"
#include "fmu_builder.hpp"
#include "dieselmpc/observers/csv_recorder.hpp"
#include "dieselmpc/observers/kpi.hpp"
#include "dieselmpc/observers/progress.hpp"
#include "ssd_text.hpp"
#include "dieselmpc/system/system.hpp"

using namespace dieselmpc::master;
using namespace dmpc_test;

namespace {

struct SystemDir : Scratch {
  SystemDir() {
    for (const char* f : {"Gain.fmu", "Integrator.fmu", "Failer.fmu"}) fs::copy_file(fixture(f), path() / f);
  }
  fs::path ssd(const std::string& text, const std::string& name = "s.ssd") const {
    write_file(path() / name, text);
    return path() / name;
  }
};

const std::string kChain = ssd_component("gain", "Gain.fmu") + ssd_component("integrator", "Integrator.fmu");
// Wiring a signal in s or m into the gain's m/s input needs an explicit mapping (a 1/s constant):
// without it the master refuses the dimension mismatch.
const std::string kPerSecond = "<ssc:LinearTransformation factor=\"1\"/>";

// v(t) = t through the CSV-free API: the ramp as a two-point linear series.
TimeSeries ramp() { return TimeSeries({0.0, 10.0}, {0.0, 10.0}, Interpolation::Linear, "ramp"); }

double final_x(const System& sys, Algorithm a, double h, double stop) {
  ExecutionOptions o;
  o.algorithm = a;
  o.step = h;
  o.stop = stop;
  Execution exe(sys, o);
  exe.set_input("v", ramp());
  exe.run();
  return exe.value(*exe.find_signal("integrator.x"));
}

}  // namespace

// v = t -> gain (k = 2) -> integrator, N steps of h. By hand:
//   Gauss–Seidel: the integrator sees this step's gain output, 2 t_k:  x_N = h^2 N (N - 1)
//   Jacobi: it sees the previous one, 2 t_{k-1} (0 at k = 0):          x_N = h^2 (N - 1)(N - 2)
TEST(MasterExecution, GaussSeidelAndJacobiMatchTheHandCalculation) {
  System sys = load_ssd(fixture("gain_integrator.ssd"));
  for (int n : {10, 37}) {
    const double h = 0.1;
    EXPECT_NEAR(final_x(sys, Algorithm::GaussSeidel, h, n * h), h * h * n * (n - 1), 1e-12) << n;
    EXPECT_NEAR(final_x(sys, Algorithm::Jacobi, h, n * h), h * h * (n - 1) * (n - 2), 1e-12) << n;
  }
  // Both converge to the analytic x(t) = t^2 as h -> 0 (first order).
  double e1 = std::fabs(final_x(sys, Algorithm::GaussSeidel, 0.01, 1.0) - 1.0);
  double e2 = std::fabs(final_x(sys, Algorithm::GaussSeidel, 0.005, 1.0) - 1.0);
  EXPECT_NEAR(e1 / e2, 2.0, 0.01);
}

TEST(MasterExecution, LinearTransformationIsApplied) {
  SystemDir d;
  auto p = d.ssd(ssd_system(ssd_input("v"), kChain,
                            ssd_connection("v", "gain.u") +
                                ssd_connection("gain.y", "integrator.u", "<ssc:LinearTransformation factor=\"0.5\" offset=\"1\"/>")));
  System sys = load_ssd(p);
  // GS: u_k = 0.5 * 2 t_k + 1 = t_k + 1, so x_N = h^2 N (N - 1) / 2 + N h.
  const int n = 10;
  const double h = 0.1;
  EXPECT_NEAR(final_x(sys, Algorithm::GaussSeidel, h, n * h), h * h * n * (n - 1) / 2 + n * h, 1e-12);
}

TEST(MasterExecution, ParametersAndStartFromTheSystem) {
  System sys = load_ssd(fixture("gain_integrator.ssd"), {"gain.k=4", "integrator.x0=1.5"});
  ExecutionOptions o;  // start, stop and step from the .ssd (0, 1, 0.1)
  Execution exe(sys, o);
  exe.set_input("v", ramp());
  auto s = exe.run();
  EXPECT_EQ(s.steps, 10u);
  EXPECT_EQ(exe.time(), 1.0);
  EXPECT_NEAR(exe.value(*exe.find_signal("x")), 1.5 + 2 * 0.01 * 90, 1e-12);  // k = 4: twice the k = 2 answer
  EXPECT_GT(s.real_time_factor, 0.0);
}

TEST(MasterExecution, ShortenedLastStepAndZeroOrderHold) {
  System sys = load_ssd(fixture("gain_integrator.ssd"));
  ExecutionOptions o;
  o.step = 0.3;
  o.stop = 1.0;  // 0.3, 0.6, 0.9, then 0.1
  Execution exe(sys, o);
  exe.set_input("v", TimeSeries({0.0, 0.5}, {1.0, 3.0}, Interpolation::ZeroOrderHold, "steps"));
  exe.run();
  EXPECT_EQ(exe.steps_done(), 4u);
  // u held per step from v(t_k): 1, 1, 3, 3 times k = 2, over steps 0.3, 0.3, 0.3, 0.1.
  EXPECT_NEAR(exe.value(*exe.find_signal("x")), 2 * (0.3 + 0.3 + 3 * 0.3 + 3 * 0.1), 1e-12);
}

TEST(MasterExecution, InputsFromCsvAndErrors) {
  System sys = load_ssd(fixture("gain_integrator.ssd"));
  {
    Execution exe(sys, {});
    auto series = load_input_csv(fixture("ramp.csv"), Interpolation::Linear);
    EXPECT_TRUE(exe.set_inputs(series).empty());
    exe.run();
    EXPECT_NEAR(exe.value(*exe.find_signal("x")), 0.9, 1e-12);
  }
  {
    Execution exe(sys, {});
    EXPECT_THROW(exe.run(), SimulationError);  // v has no value
  }
  {
    Execution exe(sys, {});
    exe.set_input("v", std::function<double(double)>([](double t) { return t > 0.45 ? std::nan("") : t; }));
    try {
      exe.run();
      FAIL();
    } catch (const SimulationError& e) {
      EXPECT_NE(std::string(e.what()).find("NaN"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("v -> gain.u"), std::string::npos) << e.what();
    }
  }
  {
    Execution exe(sys, {});
    EXPECT_THROW(exe.set_input("nope", 1.0), SimulationError);
    EXPECT_THROW(exe.set_input("gain.u", 1.0), SimulationError);  // already fed by a connection
  }
  EXPECT_THROW(TimeSeries({0, 1, 0.5}, {0, 0, 0}, Interpolation::Linear), std::invalid_argument);
}

TEST(MasterExecution, FailingFmuKeepsEveryRowUpToTheFailure) {
  SystemDir d;
  auto p = d.ssd(ssd_system("", ssd_component("failer", "Failer.fmu") + kChain,
                            ssd_connection("failer.y", "gain.u", kPerSecond) + ssd_connection("gain.y", "integrator.u")));
  System sys = load_ssd(p, {"failer.fail_time=0.35"});
  Execution exe(sys, {});
  auto rec = record_csv(exe, d / "out.csv", {"failer.y", "integrator.x"});
  try {
    exe.run();
    FAIL() << "the run should fail";
  } catch (const StepError& e) {
    std::string m = e.what();
    EXPECT_EQ(e.component(), "failer");
    EXPECT_NEAR(e.time(), 0.3, 1e-12);
    EXPECT_EQ(e.status(), fmi2Error);
    EXPECT_NE(m.find("component 'failer'"), std::string::npos) << m;
    EXPECT_NE(m.find("t = 0.3"), std::string::npos) << m;
    EXPECT_NE(m.find("fmi2Error"), std::string::npos) << m;
    EXPECT_NE(m.find("deliberate failure"), std::string::npos) << m;  // the FMU's log
  }
  auto t = dieselmpc::csv::read_csv(d / "out.csv");
  ASSERT_EQ(t.rows(), 4u);  // t = 0, 0.1, 0.2, 0.3
  EXPECT_NEAR(t.column("time").back(), 0.3, 1e-12);
  EXPECT_EQ(t.unit("failer.y"), "s");
  // GS: the gain sees failer.y = t_{k+1}; x(0.3) = h * 2 (0.1 + 0.2 + 0.3).
  EXPECT_NEAR(t.column("integrator.x").back(), 0.1 * 2 * 0.6, 1e-12);
}

TEST(MasterExecution, RetryWithSmallerStepUsesFmuState) {
  SystemDir d;
  auto p = d.ssd(ssd_system("", ssd_component("failer", "Failer.fmu") + kChain,
                            ssd_connection("failer.y", "gain.u", kPerSecond) + ssd_connection("gain.y", "integrator.u")));
  System sys = load_ssd(p, {"failer.max_step=0.05"});  // discards every 0.1 step
  {
    ExecutionOptions o;
    Execution exe(sys, o);
    EXPECT_THROW(exe.run(), StepError);
  }
  ExecutionOptions o;
  o.retry_smaller_step = true;
  Execution exe(sys, o);
  auto s = exe.run();
  EXPECT_EQ(s.steps, 10u);
  EXPECT_EQ(s.retries, 10u);  // each step redone once as two halves
  // Restoring state must leave no trace of the discarded attempts: x = sum over the 20 half steps
  // of 0.05 * 2 * failer.y(t_{j+1}) = 0.1 * 0.05 * (1 + ... + 20).
  EXPECT_NEAR(exe.value(*exe.find_signal("integrator.x")), 0.1 * 0.05 * 210, 1e-12);
  // A hard error at 0.35 is retried down to max_halvings, then reported near 0.35.
  System sys2 = load_ssd(p, {"failer.fail_time=0.35"});
  o.max_halvings = 3;
  Execution exe2(sys2, o);
  try {
    exe2.run();
    FAIL();
  } catch (const StepError& e) {
    // 0.3 -> 0.35 succeeds as a half step; from 0.35 every sub-step fails, down to 0.1 / 2^3.
    EXPECT_NEAR(e.time(), 0.35, 1e-12);
    EXPECT_NEAR(e.step(), 0.0125, 1e-12);
    EXPECT_EQ(exe2.steps_done(), 3u);
  }
}

TEST(MasterExecution, RetryNeedsDeclaredFmuState) {
  SystemDir d;
  edited_fmu("Failer.fmu", d / "FailerNoState.fmu", [](std::string x) {
    return replace(x, "canGetAndSetFMUstate=\"true\"", "canGetAndSetFMUstate=\"false\"");
  });
  auto p = d.ssd(ssd_system("", ssd_component("failer", "FailerNoState.fmu"), ""));
  System sys = load_ssd(p);
  ExecutionOptions o;
  o.retry_smaller_step = true;
  Execution exe(sys, o);
  try {
    exe.run();
    FAIL();
  } catch (const SimulationError& e) {
    EXPECT_NE(std::string(e.what()).find("canGetAndSetFMUstate"), std::string::npos) << e.what();
  }
}

TEST(MasterExecution, FeedbackLoopThroughAnIntegratorIsExponential) {
  SystemDir d;
  // x' = k x with k = -1 (gain fed by the integrator): GS gives x_N = x0 (1 + k h)^N exactly.
  auto p = d.ssd(ssd_system("", kChain, ssd_connection("gain.y", "integrator.u") + ssd_connection("integrator.x", "gain.u", kPerSecond)));
  System sys = load_ssd(p, {"gain.k=-1", "integrator.x0=1"});
  ExecutionOptions o;
  o.step = 0.01;
  o.stop = 1.0;
  Execution exe(sys, o);
  exe.run();
  EXPECT_NEAR(exe.value(*exe.find_signal("integrator.x")), std::pow(0.99, 100), 1e-12);
}

TEST(MasterExecution, ParallelExecutionsOfOneSystem) {
  System sys = load_ssd(fixture("gain_integrator.ssd"));
  std::vector<double> result(4);
  std::vector<std::thread> threads;
  for (int i = 0; i < 4; ++i)
    threads.emplace_back([&, i] {
      Execution exe(sys, {});
      exe.set_parameter("gain.k", std::to_string(i + 1));
      exe.set_input("v", ramp());
      exe.run();
      result[i] = exe.value(*exe.find_signal("x"));
    });
  for (auto& t : threads) t.join();
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(result[i], (i + 1) * 0.5 * 0.9, 1e-12) << i;
}

TEST(MasterExecution, StepByStepApiAndRecordedColumns) {
  System sys = load_ssd(fixture("gain_integrator.ssd"));
  Execution exe(sys, {});
  exe.set_input("v", ramp());
  Scratch s;
  auto rec = record_csv(exe, s / "r.csv", {"integrator.x", "gain.k", "gain.u"}, 5);
  exe.initialize();
  EXPECT_EQ(exe.time(), 0.0);
  int n = 0;
  while (exe.step()) ++n;
  EXPECT_EQ(n, 9);
  exe.finish();
  auto t = dieselmpc::csv::read_csv(s / "r.csv");
  EXPECT_EQ(t.names, (std::vector<std::string>{"time", "integrator.x", "gain.k", "gain.u"}));
  ASSERT_EQ(t.rows(), 3u);  // t = 0, 0.5, 1.0
  EXPECT_EQ(t.column("time")[1], 0.5);
  EXPECT_EQ(t.column("gain.k")[2], 2.0);
}

TEST(MasterExecution, AlgebraicLoopBrokenByAOneStepDelay) {
  SystemDir d;
  // A vendor-style FMU that declares its output depends on its input (here falsely: x has no
  // feedthrough). The feedback loop then looks algebraic and is refused unless a delay is allowed.
  edited_fmu("Integrator.fmu", d / "IntegratorFt.fmu", [](std::string x) {
    return replace(x, "<Outputs><Unknown index=\"3\" dependencies=\"\"/></Outputs>", "<Outputs><Unknown index=\"3\"/></Outputs>");
  });
  auto p = d.ssd(ssd_system("", ssd_component("gain", "Gain.fmu") + ssd_component("integrator", "IntegratorFt.fmu"),
                            ssd_connection("gain.y", "integrator.u") + ssd_connection("integrator.x", "gain.u", kPerSecond)));
  EXPECT_THROW(load_ssd(p, {"gain.k=-1", "integrator.x0=1"}), SystemError);
  System sys = load_ssd(p, {"gain.k=-1", "integrator.x0=1"}, {}, true);
  ASSERT_EQ(sys.warnings().size(), 1u);
  EXPECT_NE(sys.warnings()[0].find("one-step delay on integrator.x -> gain.u"), std::string::npos) << sys.warnings()[0];
  EXPECT_TRUE(sys.connections()[1].delayed);
  EXPECT_EQ(sys.gauss_seidel_order(), (std::vector<std::size_t>{0, 1}));
  // The gain sees x(t_k) (delayed), the integrator the gain's new output: x_N = (1 - h)^N.
  ExecutionOptions o;
  o.step = 0.01;
  o.stop = 1.0;
  Execution exe(sys, o);
  exe.run();
  EXPECT_NEAR(exe.value(*exe.find_signal("integrator.x")), std::pow(0.99, 100), 1e-12);
}

TEST(MasterExecution, DocumentedApiStyle) {
  System sys = load_ssd(fixture("gain_integrator.ssd"));
  ExecutionOptions o;
  o.algorithm = Algorithm::Jacobi;
  o.stop = 0.5;
  o.step = 0.1;
  Execution exe(sys, o);
  exe.set_input("v", [](double t) { return t; });
  auto s = exe.run();
  EXPECT_EQ(s.steps, 5u);
  EXPECT_NEAR(exe.value(*exe.find_signal("x")), 0.01 * 4 * 3, 1e-12);  // Jacobi, N = 5
}

TEST(MasterObservers, KpisMatchHandCalculations) {
  System sys = load_ssd(fixture("gain_integrator.ssd"));
  Execution exe(sys, {});
  exe.set_input("v", ramp());
  auto k = add_kpis(exe, {"v", "integrator.x", "gain.k"});
  exe.run();
  // v = t sampled at 0, 0.1, ..., 1: the trapezoid is exact for a line: integral 1/2, mean 1/2.
  EXPECT_NEAR(k->kpi("v").integral, 0.5, 1e-12);
  EXPECT_NEAR(k->kpi("v").mean, 0.5, 1e-12);
  EXPECT_EQ(k->kpi("v").max, 1.0);
  EXPECT_EQ(k->kpi("v").t_max, 1.0);
  EXPECT_EQ(k->kpi("v").min, 0.0);
  EXPECT_EQ(k->kpi("v").samples, 11u);
  // x_j = 0.01 j (j - 1): trapezoid sum = 0.1 * (sum_{j=1..9} x_j + x_10 / 2) = 0.1 * (2.4 + 0.45).
  EXPECT_NEAR(k->kpi("integrator.x").integral, 0.1 * (0.01 * 240 + 0.45), 1e-12);
  EXPECT_NEAR(k->kpi("integrator.x").final, 0.9, 1e-12);
  EXPECT_EQ(k->kpi("gain.k").mean, 2.0);
  EXPECT_NE(format_kpis(k->kpis()).find("v [m/s]: integral 0.5"), std::string::npos) << format_kpis(k->kpis());
}

TEST(MasterObservers, ProgressOnlyOnATerminalAndSummary) {
  System sys = load_ssd(fixture("gain_integrator.ssd"));
  Scratch s;
  std::FILE* f = std::fopen((s / "progress.txt").c_str(), "w+");
  ASSERT_NE(f, nullptr);
  EXPECT_FALSE(ProgressObserver(f).active());  // a file is not a terminal: quiet
  Execution exe(sys, {});
  exe.set_input("v", ramp());
  auto p = std::make_shared<ProgressObserver>(f, true);
  exe.add_observer(p);
  auto summary = exe.run();
  std::fclose(f);
  std::string text = read_file(s / "progress.txt");
  EXPECT_NE(text.find("100.0%"), std::string::npos) << text;
  EXPECT_NE(text.find("t = 1 / 1 s"), std::string::npos) << text;
  EXPECT_EQ(text.back(), '\n');
  std::string line = format_summary(summary);
  EXPECT_NE(line.find("10 steps, 1 s simulated"), std::string::npos) << line;
  EXPECT_NE(line.find("real-time factor"), std::string::npos) << line;
}

// CPU-time accounting: an observer that sleeps 2 ms per step adds wall time but (almost) no CPU time to the
// run thread; one that spins until the process CPU clock (a second clock, this test being single-threaded)
// has advanced 2 ms adds that much CPU time. The per-component doStep CPU time is part of the run's.
TEST(MasterExecution, RunCpuTimeIsTheThreadsNotTheWallClock) {
  struct Busy : Observer {
    bool spin;
    explicit Busy(bool s) : spin(s) {}
    void stepped(const Execution&) override {
      if (!spin) {
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
        return;
      }
      const double until = dieselmpc::process_cpu_seconds() + 2e-3;
      volatile double x = 0;
      while (dieselmpc::process_cpu_seconds() < until) x = x + 1;
    }
  };
  System sys = load_ssd(fixture("gain_integrator.ssd"));
  for (const bool spin : {false, true}) {
    ExecutionOptions o;
    o.step = 0.01;
    o.stop = 0.5;  // 50 steps, 2 ms each in the observer: >= 0.1 s wall (and CPU when spinning)
    o.time_components = true;
    Execution exe(sys, o);
    exe.set_input("v", ramp());
    exe.add_observer(std::make_shared<Busy>(spin));
    const RunSummary r = exe.run();
    EXPECT_GE(r.wall_seconds, 0.1);
    if (spin)
      EXPECT_GE(r.cpu_seconds, 0.1) << "a spinning thread uses CPU";
    else
      EXPECT_LT(r.cpu_seconds, 0.05) << "a sleeping thread uses no CPU";
    ASSERT_EQ(r.do_step_cpu_seconds.size(), 2u);
    double in_fmus = 0;
    for (std::size_t c = 0; c < 2; ++c) {
      EXPECT_GE(r.do_step_cpu_seconds[c], 0.0);
      in_fmus += r.do_step_cpu_seconds[c];
    }
    EXPECT_LE(in_fmus, r.cpu_seconds);
  }
}
