#include <cstring>
#include <thread>

#include "test_support.hpp"

namespace fmi_layer_test {
namespace {

TEST(FmiLifecycle, VersionAndPlatform) {
  auto& lib = fixture_lib();
  EXPECT_STREQ(lib.fmi2GetVersion(), "2.0");
  EXPECT_STREQ(lib.fmi2GetTypesPlatform(), "default");
}

TEST(FmiLifecycle, FullRunMatchesClosedForm) {
  auto& lib = fixture_lib();
  LogSink sink;
  Instance inst(lib, sink);
  ASSERT_TRUE(inst) << sink.all();
  ASSERT_EQ(lib.fmi2SetupExperiment(inst.get(), fmi2True, 1e-6, 0.0, fmi2True, 10.0), fmi2OK);
  ASSERT_EQ(inst.set_real("T", 0.5), fmi2OK);
  ASSERT_EQ(inst.set_real("y_start", 0.2), fmi2OK);
  ASSERT_EQ(inst.set_string("label", "lifecycle"), fmi2OK);
  ASSERT_EQ(lib.fmi2EnterInitializationMode(inst.get()), fmi2OK) << sink.all();
  ASSERT_EQ(inst.set_real("u", 0.8), fmi2OK);
  // InitialUnknowns are available in initialization mode.
  EXPECT_EQ(inst.real("y"), 0.2);
  EXPECT_DOUBLE_EQ(inst.real("y_ff"), 2.0 * kGainScale * 0.8);
  EXPECT_EQ(inst.real("gain_scale"), kGainScale);
  EXPECT_DOUBLE_EQ(inst.real("T_ms"), 500.0);
  ASSERT_EQ(lib.fmi2ExitInitializationMode(inst.get()), fmi2OK);

  double y = 0.2, t = 0.0;
  const double h = 0.1;
  for (int k = 0; k < 100; ++k) {
    ASSERT_EQ(inst.step(t, h), fmi2OK) << sink.all();
    t += h;
    y = lag_exact(y, 2.0 * kGainScale * 0.8, 0.5, h);
    ASSERT_NEAR(inst.real("y"), y, 1e-14) << "k=" << k;
  }
  // Against the analytic step response, independently of the recursion above.
  EXPECT_NEAR(inst.real("y"), 2.0 + (0.2 - 2.0) * std::exp(-10.0 / 0.5), 1e-12);
  EXPECT_EQ(inst.integer("steps"), 100);
  const fmi2ValueReference label = vr("label");
  fmi2String s = nullptr;
  ASSERT_EQ(lib.fmi2GetString(inst.get(), &label, 1, &s), fmi2OK);
  EXPECT_STREQ(s, "lifecycle");
  ASSERT_EQ(lib.fmi2Terminate(inst.get()), fmi2OK);
  EXPECT_NEAR(inst.real("y"), y, 1e-14);  // values stay readable after fmi2Terminate
}

TEST(FmiLifecycle, BooleanInputHoldsTheState) {
  auto& lib = fixture_lib();
  LogSink sink;
  Instance inst(lib, sink);
  ASSERT_TRUE(inst);
  inst.initialize();
  ASSERT_EQ(inst.set_real("u", 1.0), fmi2OK);
  ASSERT_EQ(inst.step(0.0, 1.0), fmi2OK);
  const double y1 = inst.real("y");
  ASSERT_EQ(inst.set_bool("hold", true), fmi2OK);
  ASSERT_EQ(inst.step(1.0, 1.0), fmi2OK);
  EXPECT_EQ(inst.real("y"), y1);
  const fmi2ValueReference hold = vr("hold");
  fmi2Boolean b = fmi2False;
  ASSERT_EQ(lib.fmi2GetBoolean(inst.get(), &hold, 1, &b), fmi2OK);
  EXPECT_EQ(b, fmi2True);
  ASSERT_EQ(inst.set_bool("hold", false), fmi2OK);
  ASSERT_EQ(inst.step(2.0, 1.0), fmi2OK);
  EXPECT_NEAR(inst.real("y"), lag_exact(y1, 2.5, 1.0, 1.0), 1e-14);
}

TEST(FmiLifecycle, IntegerParameter) {
  auto& lib = fixture_lib();
  LogSink sink;
  Instance inst(lib, sink);
  ASSERT_TRUE(inst);
  ASSERT_EQ(inst.set_int("step_increment", 3), fmi2OK);
  inst.initialize();
  ASSERT_EQ(inst.step(0.0, 0.1), fmi2OK);
  EXPECT_EQ(inst.integer("steps"), 3);
  ASSERT_EQ(inst.set_int("step_increment", 10), fmi2OK);  // tunable, at the max
  ASSERT_EQ(inst.step(0.1, 0.1), fmi2OK);
  EXPECT_EQ(inst.integer("steps"), 13);
  EXPECT_EQ(inst.integer("step_increment"), 10);
  EXPECT_EQ(inst.set_int("step_increment", 11), fmi2Error);
  EXPECT_TRUE(sink.contains("value 11 of 'step_increment'")) << sink.all();
  EXPECT_TRUE(sink.contains("outside [1, 10]")) << sink.all();
}

TEST(FmiLifecycle, DirectFeedthroughIsRecomputedAfterSettingAnInput) {
  auto& lib = fixture_lib();
  LogSink sink;
  Instance inst(lib, sink);
  ASSERT_TRUE(inst);
  inst.initialize();
  ASSERT_EQ(inst.step(0.0, 0.5), fmi2OK);
  ASSERT_EQ(inst.set_real("u", 3.0), fmi2OK);
  EXPECT_DOUBLE_EQ(inst.real("y_ff"), 2.0 * kGainScale * 3.0);
  ASSERT_EQ(inst.set_real("K", 4.0), fmi2OK);  // tunable between steps
  EXPECT_DOUBLE_EQ(inst.real("y_ff"), 4.0 * kGainScale * 3.0);
  EXPECT_EQ(inst.real("y"), 0.0);  // the state did not move without a step
}

TEST(FmiLifecycle, VariableStepSizesAreExact) {
  auto& lib = fixture_lib();
  LogSink sink;
  Instance inst(lib, sink);
  ASSERT_TRUE(inst);
  inst.initialize();
  ASSERT_EQ(inst.set_real("u", 1.0), fmi2OK);
  const double steps[] = {0.1, 0.25, 0.013, 1.7, 1e-4, 0.5};
  double t = 0.0;
  for (double h : steps) {
    ASSERT_EQ(inst.step(t, h), fmi2OK) << sink.all();
    t += h;
  }
  EXPECT_NEAR(inst.real("y"), 2.5 * (1.0 - std::exp(-t / 1.0)), 1e-13);
}

TEST(FmiLifecycle, CommunicationPointComparedWithRelativeTolerance) {
  auto& lib = fixture_lib();
  LogSink sink;
  Instance inst(lib, sink);
  ASSERT_TRUE(inst);
  inst.initialize();
  ASSERT_EQ(inst.step(0.0, 2.9500000000000002), fmi2OK);
  // The checklist's case: a master's own accumulation differs in the 12th digit.
  EXPECT_EQ(inst.step(2.950000000003, 0.05), fmi2OK) << sink.all();
  // A skipped step is an error.
  EXPECT_EQ(inst.step(3.1, 0.05), fmi2Error);
  EXPECT_TRUE(sink.contains("differs from the FMU's time")) << sink.all();
}

TEST(FmiLifecycle, StopTimeIsHonoured) {
  auto& lib = fixture_lib();
  LogSink sink;
  Instance inst(lib, sink);
  ASSERT_TRUE(inst);
  inst.initialize(0.0, true, 1.0);
  double t = 0.0;
  for (int k = 0; k < 10; ++k) {  // 10 x 0.1 accumulates to 0.9999999999999999
    ASSERT_EQ(inst.step(t, 0.1), fmi2OK) << "k=" << k << "\n" << sink.all();
    t += 0.1;
  }
  EXPECT_EQ(inst.step(t, 0.1), fmi2Error);
  EXPECT_TRUE(sink.contains("beyond stopTime")) << sink.all();
}

TEST(FmiLifecycle, ResetReturnsToFreshInstance) {
  auto& lib = fixture_lib();
  LogSink sink;
  Instance a(lib, sink, "a");
  ASSERT_TRUE(a);
  ASSERT_EQ(a.set_real("T", 0.3), fmi2OK);
  a.initialize();
  const auto first = run_steps(a, 0.0, 0.1, 20, [](int k) { return std::sin(0.3 * k); });
  ASSERT_EQ(a.set_real("K", 7.0), fmi2OK);
  ASSERT_EQ(a.step(2.0, 0.1), fmi2OK);
  ASSERT_EQ(a.integer("steps"), 21);
  ASSERT_EQ(lib.fmi2Reset(a.get()), fmi2OK);
  // Back to the start values: T=1 again unless set, K=2, steps restarted.
  ASSERT_EQ(a.set_real("T", 0.3), fmi2OK);
  a.initialize();
  EXPECT_EQ(a.integer("steps"), 0);
  const auto second = run_steps(a, 0.0, 0.1, 20, [](int k) { return std::sin(0.3 * k); });
  EXPECT_EQ(first, second);  // bit-identical
}

TEST(FmiLifecycle, ParallelInstancesEqualSerialRuns) {
  auto& lib = fixture_lib();
  constexpr int kSteps = 2000;
  auto input_a = [](int k) { return std::sin(0.01 * k); };
  auto input_b = [](int k) { return k % 300 < 150 ? 1.0 : -0.5; };
  auto run = [&](const char* name, double T, auto input, std::vector<double>& out) {
    LogSink sink;
    Instance inst(lib, sink, name);
    ASSERT_TRUE(inst);
    ASSERT_EQ(inst.set_real("T", T), fmi2OK);
    inst.initialize();
    out = run_steps(inst, 0.0, 0.01, kSteps, input);
  };
  std::vector<double> serial_a, serial_b, par_a, par_b;
  run("serial_a", 0.2, input_a, serial_a);
  run("serial_b", 0.7, input_b, serial_b);
  std::thread ta([&] { run("par_a", 0.2, input_a, par_a); });
  std::thread tb([&] { run("par_b", 0.7, input_b, par_b); });
  ta.join();
  tb.join();
  ASSERT_EQ(par_a.size(), static_cast<std::size_t>(kSteps));
  EXPECT_EQ(serial_a, par_a);
  EXPECT_EQ(serial_b, par_b);
  EXPECT_NE(serial_a, serial_b);
}

TEST(FmiLifecycle, DiscardReportsLastSuccessfulTime) {
  auto& lib = fixture_lib();
  LogSink sink;
  Instance inst(lib, sink);
  ASSERT_TRUE(inst);
  inst.initialize();
  ASSERT_EQ(inst.set_real("u", 1.0), fmi2OK);
  ASSERT_EQ(inst.step(0.0, 0.5), fmi2OK);
  fmi2FMUstate before = nullptr;
  ASSERT_EQ(lib.fmi2GetFMUstate(inst.get(), &before), fmi2OK);
  ASSERT_EQ(inst.set_real("u_discard_above", 0.5), fmi2OK);
  EXPECT_EQ(inst.step(0.5, 0.5), fmi2Discard);
  EXPECT_TRUE(sink.contains("above u_discard_above")) << sink.all();
  fmi2Real last = -1;
  ASSERT_EQ(lib.fmi2GetRealStatus(inst.get(), fmi2LastSuccessfulTime, &last), fmi2OK);
  EXPECT_EQ(last, 0.5);
  fmi2Boolean terminated = fmi2True;
  ASSERT_EQ(lib.fmi2GetBooleanStatus(inst.get(), fmi2Terminated, &terminated), fmi2OK);
  EXPECT_EQ(terminated, fmi2False);
  // In stepFailed no further step is possible; a rollback is.
  ASSERT_EQ(lib.fmi2SetFMUstate(inst.get(), before), fmi2OK);
  ASSERT_EQ(inst.step(0.5, 0.5), fmi2OK);
  EXPECT_NEAR(inst.real("y"), 2.5 * (1.0 - std::exp(-1.0)), 1e-14);
  ASSERT_EQ(lib.fmi2FreeFMUstate(inst.get(), &before), fmi2OK);
  EXPECT_EQ(before, nullptr);
}

TEST(FmiLifecycle, DebugLoggingCategories) {
  auto& lib = fixture_lib();
  LogSink sink;
  Instance inst(lib, sink);
  ASSERT_TRUE(inst);
  inst.initialize();
  EXPECT_EQ(sink.count_category("logEvents"), 0u) << "loggingOn=false must keep events quiet";
  const fmi2String events[] = {"logEvents"};
  ASSERT_EQ(lib.fmi2SetDebugLogging(inst.get(), fmi2True, 1, events), fmi2OK);
  ASSERT_EQ(lib.fmi2Terminate(inst.get()), fmi2OK);
  EXPECT_EQ(sink.count_category("logEvents"), 1u) << sink.all();
  ASSERT_EQ(lib.fmi2SetDebugLogging(inst.get(), fmi2False, 0, nullptr), fmi2OK);
  ASSERT_EQ(lib.fmi2Reset(inst.get()), fmi2OK);
  EXPECT_EQ(sink.count_category("logEvents"), 1u);
  const fmi2String bogus[] = {"logNoSuchCategory"};
  EXPECT_EQ(lib.fmi2SetDebugLogging(inst.get(), fmi2True, 1, bogus), fmi2Error);
  EXPECT_TRUE(sink.contains("logNoSuchCategory"));
  // Errors are reported even with logging off, under logStatusError, with status fmi2Error.
  std::lock_guard<std::mutex> lock(sink.mutex);
  ASSERT_FALSE(sink.entries.empty());
  EXPECT_EQ(sink.entries.back().category, "logStatusError");
  EXPECT_EQ(sink.entries.back().status, fmi2Error);
  EXPECT_EQ(sink.entries.back().instance, "lag");
}

TEST(FmiLifecycle, LoggingOnAtInstantiateEnablesEvents) {
  auto& lib = fixture_lib();
  LogSink sink;
  Instance inst(lib, sink, "verbose", fixture_resources_uri(), fixture_guid(), true);
  ASSERT_TRUE(inst);
  inst.initialize();
  EXPECT_GE(sink.count_category("logEvents"), 3u) << sink.all();
}

}  // namespace
}  // namespace fmi_layer_test
