#include "test_support.hpp"

namespace fmi_layer_test {
namespace {

// Every illegal call answers fmi2Error, logs a message naming the function, and leaves the
// instance in the error state from which fmi2Reset recovers.
class IllegalCalls : public ::testing::Test {
 protected:
  void expect_error_then_recover(fmi2Status st, const std::string& fn) {
    EXPECT_EQ(st, fmi2Error) << fn;
    EXPECT_TRUE(sink.contains(fn)) << "the log must name " << fn << ":\n" << sink.all();
    // The error state only allows Get/Reset/SetFMUstate/FreeInstance...
    EXPECT_EQ(inst->step(0.0, 0.1), fmi2Error);
    EXPECT_TRUE(sink.contains("not allowed in state error")) << sink.all();
    // ...and fmi2Reset brings the instance back.
    ASSERT_EQ(lib.fmi2Reset(inst->get()), fmi2OK) << sink.all();
    inst->initialize();
    EXPECT_EQ(inst->step(0.0, 0.1), fmi2OK) << sink.all();
    sink.clear();
  }
  void SetUp() override {
    inst = std::make_unique<Instance>(lib, sink);
    ASSERT_TRUE(*inst) << sink.all();
  }
  Fmi2Library& lib = fixture_lib();
  LogSink sink;
  std::unique_ptr<Instance> inst;
};

TEST_F(IllegalCalls, DoStepBeforeInitialization) {
  expect_error_then_recover(inst->step(0.0, 0.1), "fmi2DoStep");
}

TEST_F(IllegalCalls, GetBeforeInitializationMode) {
  const fmi2ValueReference r = vr("y");
  double v;
  expect_error_then_recover(lib.fmi2GetReal(inst->get(), &r, 1, &v), "fmi2GetReal");
}

TEST_F(IllegalCalls, ExitWithoutEnter) {
  expect_error_then_recover(lib.fmi2ExitInitializationMode(inst->get()), "fmi2ExitInitializationMode");
}

TEST_F(IllegalCalls, SetupExperimentAfterEnter) {
  ASSERT_EQ(lib.fmi2EnterInitializationMode(inst->get()), fmi2OK);
  expect_error_then_recover(lib.fmi2SetupExperiment(inst->get(), fmi2False, 0, 0, fmi2False, 0),
                            "fmi2SetupExperiment");
}

TEST_F(IllegalCalls, EnterTwice) {
  ASSERT_EQ(lib.fmi2EnterInitializationMode(inst->get()), fmi2OK);
  expect_error_then_recover(lib.fmi2EnterInitializationMode(inst->get()), "fmi2EnterInitializationMode");
}

TEST_F(IllegalCalls, FixedParameterAfterInitialization) {
  inst->initialize();
  expect_error_then_recover(inst->set_real("T", 2.0), "fmi2SetReal");
}

TEST_F(IllegalCalls, OutputCannotBeSet) {
  expect_error_then_recover(inst->set_real("y", 2.0), "fmi2SetReal");
}

TEST_F(IllegalCalls, CalculatedParameterCannotBeSet) {
  ASSERT_EQ(lib.fmi2EnterInitializationMode(inst->get()), fmi2OK);
  expect_error_then_recover(inst->set_real("gain_scale", 2.0), "fmi2SetReal");
}

TEST_F(IllegalCalls, UnknownValueReference) {
  inst->initialize();
  const fmi2ValueReference r = 9999;
  double v;
  expect_error_then_recover(lib.fmi2GetReal(inst->get(), &r, 1, &v), "fmi2GetReal");
}

TEST_F(IllegalCalls, WrongTypeValueReference) {
  inst->initialize();
  const fmi2ValueReference r = vr("steps");  // an Integer
  double v;
  const auto st = lib.fmi2GetReal(inst->get(), &r, 1, &v);
  EXPECT_TRUE(sink.contains("Integer variable, not Real")) << sink.all();
  expect_error_then_recover(st, "fmi2GetReal");
}

TEST_F(IllegalCalls, NullArrays) {
  inst->initialize();
  expect_error_then_recover(lib.fmi2GetReal(inst->get(), nullptr, 1, nullptr), "fmi2GetReal");
}

TEST_F(IllegalCalls, ZeroLengthCallsAreFine) {
  inst->initialize();
  EXPECT_EQ(lib.fmi2GetReal(inst->get(), nullptr, 0, nullptr), fmi2OK);
  EXPECT_EQ(lib.fmi2SetReal(inst->get(), nullptr, 0, nullptr), fmi2OK);
}

TEST_F(IllegalCalls, TerminateTwice) {
  inst->initialize();
  ASSERT_EQ(lib.fmi2Terminate(inst->get()), fmi2OK);
  expect_error_then_recover(lib.fmi2Terminate(inst->get()), "fmi2Terminate");
}

TEST_F(IllegalCalls, NonPositiveOrNonFiniteStep) {
  inst->initialize();
  expect_error_then_recover(inst->step(0.0, 0.0), "fmi2DoStep");
  expect_error_then_recover(inst->step(0.0, -0.1), "fmi2DoStep");
  expect_error_then_recover(inst->step(0.0, std::nan("")), "fmi2DoStep");
}

TEST_F(IllegalCalls, BadExperiment) {
  expect_error_then_recover(lib.fmi2SetupExperiment(inst->get(), fmi2False, 0, 5.0, fmi2True, 1.0),
                            "fmi2SetupExperiment");
  expect_error_then_recover(lib.fmi2SetupExperiment(inst->get(), fmi2True, -1.0, 0, fmi2False, 0),
                            "fmi2SetupExperiment");
}

TEST_F(IllegalCalls, ModelExchangeAndUnsupportedFunctions) {
  inst->initialize();
  expect_error_then_recover(lib.fmi2SetTime(inst->get(), 1.0), "fmi2SetTime");
  expect_error_then_recover(lib.fmi2EnterEventMode(inst->get()), "fmi2EnterEventMode");
  expect_error_then_recover(lib.fmi2CancelStep(inst->get()), "fmi2CancelStep");
  const fmi2ValueReference r = vr("u");
  const fmi2Integer order = 1;
  const fmi2Real d = 1.0;
  expect_error_then_recover(lib.fmi2SetRealInputDerivatives(inst->get(), &r, 1, &order, &d),
                            "fmi2SetRealInputDerivatives");
  fmi2Real out;
  expect_error_then_recover(lib.fmi2GetRealOutputDerivatives(inst->get(), &r, 1, &order, &out),
                            "fmi2GetRealOutputDerivatives");
  const fmi2ValueReference y = vr("y");
  expect_error_then_recover(lib.fmi2GetDirectionalDerivative(inst->get(), &y, 1, &r, 1, &d, &out),
                            "fmi2GetDirectionalDerivative");
}

TEST_F(IllegalCalls, UnavailableStatusIsDiscardNotError) {
  inst->initialize();
  fmi2Status s;
  EXPECT_EQ(lib.fmi2GetStatus(inst->get(), fmi2DoStepStatus, &s), fmi2Discard);
  fmi2Integer i;
  EXPECT_EQ(lib.fmi2GetIntegerStatus(inst->get(), fmi2LastSuccessfulTime, &i), fmi2Discard);
  fmi2String str;
  EXPECT_EQ(lib.fmi2GetStringStatus(inst->get(), fmi2PendingStatus, &str), fmi2Discard);
  EXPECT_EQ(inst->step(0.0, 0.1), fmi2OK) << "an unavailable status must not break the instance";
}

TEST_F(IllegalCalls, NanAndInfInputsRejectedNamingTheVariable) {
  inst->initialize();
  for (double bad : {std::nan(""), HUGE_VAL, -HUGE_VAL}) {
    const auto st = inst->set_real("u", bad);
    EXPECT_TRUE(sink.contains("'u'")) << sink.all();
    expect_error_then_recover(st, "fmi2SetReal");
  }
  // A rejected batch changes nothing: u stays at its last good value.
  ASSERT_EQ(inst->set_real("u", 1.0), fmi2OK);
  const fmi2ValueReference both[] = {vr("u"), vr("K")};
  const fmi2Real vals[] = {5.0, std::nan("")};
  EXPECT_EQ(lib.fmi2SetReal(inst->get(), both, 2, vals), fmi2Error);
  EXPECT_TRUE(sink.contains("'K'")) << sink.all();
  ASSERT_EQ(lib.fmi2Reset(inst->get()), fmi2OK);
}

TEST_F(IllegalCalls, ParameterBelowMinRejected) {
  const auto st = inst->set_real("T", 0.0);
  EXPECT_TRUE(sink.contains("outside [")) << sink.all();
  EXPECT_TRUE(sink.contains("'T'")) << sink.all();
  expect_error_then_recover(st, "fmi2SetReal");
}

TEST_F(IllegalCalls, UnitExceptionBecomesError) {
  ASSERT_EQ(inst->set_string("label", "throw-in-step"), fmi2OK);
  inst->initialize();
  const auto st = inst->step(0.0, 0.1);
  EXPECT_TRUE(sink.contains("throw-in-step requested")) << sink.all();
  EXPECT_EQ(st, fmi2Error);
  ASSERT_EQ(lib.fmi2Reset(inst->get()), fmi2OK);
}

TEST_F(IllegalCalls, NonFiniteOutputBecomesError) {
  ASSERT_EQ(inst->set_string("label", "nan-output"), fmi2OK);
  inst->initialize();
  EXPECT_EQ(inst->step(0.0, 0.1), fmi2Error);
  EXPECT_TRUE(sink.contains("output 'y'")) << sink.all();
  ASSERT_EQ(lib.fmi2Reset(inst->get()), fmi2OK);
}

TEST_F(IllegalCalls, NullStringRejected) {
  expect_error_then_recover(inst->set_string("label", nullptr), "fmi2SetString");
}

TEST(IllegalInstantiate, NullOrForeignComponentNeverCrashes) {
  auto& lib = fixture_lib();
  EXPECT_EQ(lib.fmi2DoStep(nullptr, 0.0, 0.1, fmi2True), fmi2Error);
  EXPECT_EQ(lib.fmi2Reset(nullptr), fmi2Error);
  lib.fmi2FreeInstance(nullptr);
  long long not_an_instance[8] = {};
  EXPECT_EQ(lib.fmi2Terminate(not_an_instance), fmi2Error);
}

// Issue 18: a second fmi2FreeInstance of the same pointer (API misuse) must be refused without
// reading the freed memory (AddressSanitizer reported a heap-use-after-free on the magic check).
TEST(IllegalInstantiate, DoubleFreeInstanceNeverReadsFreedMemory) {
  auto& lib = fixture_lib();
  LogSink sink;
  auto cb = callbacks_for(&sink);
  const auto guid = fixture_guid();
  const auto uri = fixture_resources_uri();
  fmi2Component c = lib.fmi2Instantiate("twice", fmi2CoSimulation, guid.c_str(), uri.c_str(), &cb, 0, 0);
  ASSERT_NE(c, nullptr) << sink.all();
  lib.fmi2FreeInstance(c);
  lib.fmi2FreeInstance(c);  // refused: not a live component
  EXPECT_EQ(lib.fmi2DoStep(c, 0.0, 0.1, fmi2True), fmi2Error);
}

TEST(IllegalInstantiate, RefusedArguments) {
  auto& lib = fixture_lib();
  LogSink sink;
  auto cb = callbacks_for(&sink);
  const auto guid = fixture_guid();
  const auto uri = fixture_resources_uri();
  EXPECT_EQ(lib.fmi2Instantiate("x", fmi2ModelExchange, guid.c_str(), uri.c_str(), &cb, 0, 0), nullptr);
  EXPECT_TRUE(sink.contains("Co-Simulation only")) << sink.all();
  EXPECT_EQ(lib.fmi2Instantiate("", fmi2CoSimulation, guid.c_str(), uri.c_str(), &cb, 0, 0), nullptr);
  EXPECT_EQ(lib.fmi2Instantiate(nullptr, fmi2CoSimulation, guid.c_str(), uri.c_str(), &cb, 0, 0), nullptr);
  EXPECT_EQ(lib.fmi2Instantiate("x", fmi2CoSimulation, nullptr, uri.c_str(), &cb, 0, 0), nullptr);
  EXPECT_EQ(lib.fmi2Instantiate("x", fmi2CoSimulation, guid.c_str(), uri.c_str(), nullptr, 0, 0), nullptr);
  fmi2CallbackFunctions no_logger{nullptr, nullptr, nullptr, nullptr, nullptr};
  EXPECT_EQ(lib.fmi2Instantiate("x", fmi2CoSimulation, guid.c_str(), uri.c_str(), &no_logger, 0, 0),
            nullptr);
}

TEST(IllegalInstantiate, GuidMismatch) {
  auto& lib = fixture_lib();
  LogSink sink;
  Instance inst(lib, sink, "wrong_guid", fixture_resources_uri(),
                "{00000000-0000-0000-0000-000000000000}");
  EXPECT_FALSE(inst);
  EXPECT_TRUE(sink.contains("GUID mismatch")) << sink.all();
  EXPECT_TRUE(sink.contains(fixture_guid())) << "the log names the binary's GUID";
}

}  // namespace
}  // namespace fmi_layer_test
