// Isolated mode (master/import/include/dieselmpc/import/isolation.hpp): the FMU's library in a child process. The broken
// Gain variants (tests/fixtures) crash, hang or exit in fmi2DoStep from t = 0.25 s on, crash in
// fmi2Instantiate, or crash/hang in their constructor at dlopen.
#include <gtest/gtest.h>
#include "dieselmpc/test_paths.hpp"

#include <malloc.h>

#include <cmath>

#include "dieselmpc/algorithm/execution.hpp"
#include "dieselmpc/csv/csv_table.hpp"
#include "fmu_builder.hpp"
#include "dieselmpc/import/fmu.hpp"
#include "dieselmpc/observers/csv_recorder.hpp"
#include "dieselmpc/system/system.hpp"

using namespace dieselmpc::master;
using namespace dmpc_test;

namespace {

LoadOptions isolated(double call_timeout_s = 600) {
  LoadOptions o;
  o.isolated = true;
  o.call_timeout_seconds = call_timeout_s;
  return o;
}

// gain_integrator.ssd next to a Gain.fmu of the given variant ("" = the good one).
struct GainSystem : Scratch {
  explicit GainSystem(const std::string& variant = "") {
    for (const char* f : {"gain_integrator.ssd", "gain.ssv", "Integrator.fmu"}) fs::copy_file(fixture(f), path() / f);
    if (variant.empty()) fs::copy_file(fixture("Gain.fmu"), path() / "Gain.fmu");
    else broken_gain_fmu(variant, path() / "Gain.fmu");
  }
  fs::path ssd() const { return path() / "gain_integrator.ssd"; }
};

TimeSeries ramp() { return TimeSeries({0.0, 10.0}, {0.0, 10.0}, Interpolation::Linear, "ramp"); }

// Runs 1 s in steps of 0.1 s recording gain.y and integrator.x; returns the error message ("" = ran).
std::string run_recorded(const System& sys, const fs::path& csv, std::vector<double>* x_out = nullptr) {
  ExecutionOptions o;
  o.step = 0.1;
  o.stop = 1.0;
  Execution exe(sys, o);
  exe.set_input("v", ramp());
  auto rec = record_csv(exe, csv, {"gain.y", "integrator.x"});
  try {
    exe.run();
  } catch (const std::exception& e) {
    return e.what();
  }
  if (x_out) *x_out = dieselmpc::csv::read_csv(csv).column("integrator.x");
  return "";
}

}  // namespace

TEST(MasterIsolation, ResultsAreBitIdenticalToInProcess) {
  GainSystem d;
  std::vector<double> in_process, isolated_x;
  ASSERT_EQ(run_recorded(load_ssd(d.ssd()), d / "a.csv", &in_process), "");
  System sys = load_ssd(d.ssd(), {}, isolated());
  ASSERT_TRUE(sys.components().front().fmu->isolated());
  ASSERT_EQ(run_recorded(sys, d / "b.csv", &isolated_x), "");
  ASSERT_EQ(in_process.size(), 11u);
  for (std::size_t i = 0; i < in_process.size(); ++i) EXPECT_EQ(in_process[i], isolated_x[i]) << i;
  EXPECT_NEAR(isolated_x.back(), 0.1 * 0.1 * 10 * 9, 1e-12);  // the hand calculation of test_execution.cpp
}

TEST(MasterIsolation, FmuStateAndStringsCrossTheProcessBoundary) {
  auto fmu = Fmu::load(fixture("Integrator.fmu"), isolated());
  Instance in(fmu, "i");
  in.setup_experiment(0, 1);
  in.enter_initialization_mode();
  in.exit_initialization_mode();
  in.set_real("u", 2.0);
  ASSERT_EQ(in.do_step(0, 0.1), fmi2OK);
  fmi2FMUstate s = in.save_state();
  const double x1 = in.get_real("x");
  ASSERT_EQ(in.do_step(0.1, 0.1), fmi2OK);
  EXPECT_NE(in.get_real("x"), x1);
  in.restore_state(s);
  EXPECT_EQ(in.get_real("x"), x1);
  if (fmu->caps().can_serialize_fmu_state) {
    auto bytes = in.serialize_state(s);
    fmi2FMUstate t = in.deserialize_state(bytes);
    in.restore_state(t);
    EXPECT_EQ(in.get_real("x"), x1);
    in.free_state(t);
  }
  in.free_state(s);
  EXPECT_EQ(std::string(fmu->api().getVersion()), "2.0");
  EXPECT_EQ(std::string(fmu->api().getTypesPlatform()), "default");
  // A pointer that is not one of its components is refused without being read.
  int not_a_component = 0;
  EXPECT_EQ(fmu->api().doStep(&not_a_component, 0, 1, fmi2True), fmi2Error);
}

TEST(MasterIsolation, CrashInDoStepIsAnErrorNamingComponentCallTimeAndSignalWithRowsKept) {
  GainSystem d("crash");
  System sys = load_ssd(d.ssd(), {}, isolated());
  const std::string m = run_recorded(sys, d / "out.csv");
  EXPECT_NE(m.find("component 'gain'"), std::string::npos) << m;
  EXPECT_NE(m.find("fmi2DoStep at t = 0.3"), std::string::npos) << m;
  EXPECT_NE(m.find("signal 11 (Segmentation fault)"), std::string::npos) << m;
  auto t = dieselmpc::csv::read_csv(d / "out.csv");
  ASSERT_EQ(t.rows(), 4u);  // t = 0, 0.1, 0.2, 0.3: every row before the failing step
  EXPECT_NEAR(t.column("time").back(), 0.3, 1e-12);
  EXPECT_NEAR(t.column("integrator.x").back(), 0.1 * 0.1 * 3 * 2, 1e-12);
}

TEST(MasterIsolation, HangInDoStepEndsAtThePerCallLimit) {
  GainSystem d("hang");
  System sys = load_ssd(d.ssd(), {}, isolated(1.0));
  const std::string m = run_recorded(sys, d / "out.csv");
  EXPECT_NE(m.find("component 'gain'"), std::string::npos) << m;
  EXPECT_NE(m.find("fmi2DoStep at t = 0.3"), std::string::npos) << m;
  EXPECT_NE(m.find("did not return within the per-call limit of 1 s"), std::string::npos) << m;
  EXPECT_EQ(dieselmpc::csv::read_csv(d / "out.csv").rows(), 4u);
}

TEST(MasterIsolation, ExitInDoStepIsNotASuccess) {
  GainSystem d("exit");
  System sys = load_ssd(d.ssd(), {}, isolated());
  const std::string m = run_recorded(sys, d / "out.csv");
  EXPECT_NE(m.find("exited with status 0 in fmi2DoStep at t = 0.3"), std::string::npos) << m;
  EXPECT_EQ(dieselmpc::csv::read_csv(d / "out.csv").rows(), 4u);
}

TEST(MasterIsolation, CrashInInstantiateOrAtLoadIsAnError) {
  Scratch s;
  auto fmu = Fmu::load(broken_gain_fmu("crash_instantiate", s / "ci.fmu"), isolated());
  try {
    Instance in(fmu, "gain");
    FAIL() << "fmi2Instantiate should fail";
  } catch (const FmuError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("the FMU crashed in fmi2Instantiate: signal 11"), std::string::npos) << m;
  }
  try {
    Fmu::load(broken_gain_fmu("crash_load", s / "cl.fmu"), isolated());
    FAIL() << "loading should fail";
  } catch (const ImportError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("cl.fmu"), std::string::npos) << m;
    EXPECT_NE(m.find("crashed in dlopen (library constructors): signal 11"), std::string::npos) << m;
  }
  try {
    Fmu::load(broken_gain_fmu("hang_load", s / "hl.fmu"), isolated(1.0));
    FAIL() << "loading should fail";
  } catch (const ImportError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("dlopen (library constructors) did not return within the per-call limit of 1 s"),
              std::string::npos) << m;
  }
}

// A run failing inside initialization mode must not see fmi2Terminate (illegal there, FMI 2.0
// section 4.2.4): the Failer fixture logs every illegal call.
TEST(MasterIsolation, NoTerminateFromInitializationMode) {
  std::vector<std::string> log;
  {
    auto fmu = Fmu::load(fixture("Gain.fmu"));
    Instance in(fmu, "g", false, [&](const std::string&, fmi2Status, const std::string&, const std::string& m) {
      log.push_back(m);
    });
    in.setup_experiment(0, 1);
    in.enter_initialization_mode();
    in.terminate();  // a no-op in initialization mode
  }  // ~Instance: straight to fmi2FreeInstance
  for (const auto& m : log) EXPECT_EQ(m.find("illegal"), std::string::npos) << m;
}

// Issue 18: every load of a project FMU (libstdc++ linked statically) left its 72 704-byte emergency
// exception pool behind; the adapter now frees it at unload. 20 in-process load/unload cycles must
// not grow the heap by anything near 20 pools.
TEST(MasterIsolation, LoadingAnFmuRepeatedlyLeavesNoPoolBehind) {
  const fs::path fmu_file = fs::path(DMPC_TEST_FMU_DIR) / "EmissionsPhysics.fmu";
  if (!fs::exists(fmu_file)) GTEST_SKIP() << fmu_file << " not built";
  auto cycle = [&] {
    auto fmu = Fmu::load(fmu_file);
    Instance in(fmu, "e");
  };
  cycle();  // first-use allocations of the process (locale, dl caches)
  const auto before = mallinfo2().uordblks;
  for (int i = 0; i < 20; ++i) cycle();
  const auto after = mallinfo2().uordblks;
  const double growth_per_load = (static_cast<double>(after) - static_cast<double>(before)) / 20.0;
  EXPECT_LT(growth_per_load, 72704.0 / 4) << "heap grows by " << growth_per_load << " bytes per FMU load";
}
