// Random call sequences: whatever order and arguments an importer uses, every call returns a
// valid fmi2Status, never crashes, and a non-OK status comes with a log message.
#include <random>

#include "test_support.hpp"

namespace fmi_layer_test {
namespace {

TEST(RandomCalls, NeverCrashAndAlwaysExplain) {
  auto& lib = fixture_lib();
  LogSink sink;
  std::mt19937_64 rng(20240531);
  auto pick = [&](int n) { return static_cast<int>(rng() % static_cast<unsigned>(n)); };
  const double reals[] = {0.0, 1.0, -3.5, 1e6, 1e-9, std::nan(""), HUGE_VAL, -HUGE_VAL, 0.1, 2.95};
  const unsigned nvars = static_cast<unsigned>(fixture_md().variables.size());
  int non_ok = 0;
  for (int round = 0; round < 20; ++round) {
    Instance inst(lib, sink, "fuzz");
    ASSERT_TRUE(inst);
    fmi2Component c = inst.get();
    std::vector<fmi2FMUstate> states;
    double t = 0.0;
    for (int k = 0; k < 400; ++k) {
      const std::size_t log_before = [&] { std::lock_guard<std::mutex> l(sink.mutex); return sink.entries.size(); }();
      fmi2ValueReference vr = static_cast<fmi2ValueReference>(pick(static_cast<int>(nvars) + 2));
      fmi2Status st = fmi2OK;
      switch (pick(16)) {
        case 0: st = lib.fmi2SetupExperiment(c, pick(2), reals[pick(10)], 0.0, pick(2), reals[pick(10)]); break;
        case 1: st = lib.fmi2EnterInitializationMode(c); break;
        case 2: st = lib.fmi2ExitInitializationMode(c); break;
        case 3: {
          const double h = reals[pick(10)];
          st = lib.fmi2DoStep(c, t, h, fmi2True);
          if (st == fmi2OK) t += h;
          break;
        }
        case 4: { double v = reals[pick(10)]; st = lib.fmi2SetReal(c, &vr, 1, &v); break; }
        case 5: { double v; st = lib.fmi2GetReal(c, &vr, 1, &v); break; }
        case 6: { int v = pick(20) - 5; st = lib.fmi2SetInteger(c, &vr, 1, &v); break; }
        case 7: { int v; st = lib.fmi2GetInteger(c, &vr, 1, &v); break; }
        case 8: { fmi2Boolean v = pick(3); st = lib.fmi2SetBoolean(c, &vr, 1, &v); break; }
        case 9: { fmi2String v = pick(4) == 0 ? nullptr : "text"; st = lib.fmi2SetString(c, &vr, 1, &v); break; }
        case 10: st = lib.fmi2Terminate(c); break;
        case 11: st = lib.fmi2Reset(c); t = 0.0; break;
        case 12: {
          fmi2FMUstate s = nullptr;
          st = lib.fmi2GetFMUstate(c, &s);
          if (st == fmi2OK) states.push_back(s);
          break;
        }
        case 13:
          if (!states.empty()) {
            st = lib.fmi2SetFMUstate(c, states[pick(static_cast<int>(states.size()))]);
            fmi2Real last = 0;
            if (st == fmi2OK && lib.fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &last) == fmi2OK) t = last;
          }
          break;
        case 14:
          if (!states.empty()) {
            size_t n = 0;
            st = lib.fmi2SerializedFMUstateSize(c, states.back(), &n);
            if (st == fmi2OK) {
              std::vector<char> b(n);
              st = lib.fmi2SerializeFMUstate(c, states.back(), b.data(), n);
              if (st == fmi2OK && n > 0) b[pick(static_cast<int>(n))] ^= static_cast<char>(1 + pick(255));
              fmi2FMUstate s = nullptr;
              const fmi2Status d = lib.fmi2DeSerializeFMUstate(c, b.data(), n, &s);
              if (d == fmi2OK) states.push_back(s);  // a flip inside a float may still be valid
            }
          }
          break;
        case 15: { fmi2Boolean v; st = lib.fmi2GetBooleanStatus(c, fmi2Terminated, &v); break; }
      }
      ASSERT_GE(static_cast<int>(st), static_cast<int>(fmi2OK));
      ASSERT_LE(static_cast<int>(st), static_cast<int>(fmi2Pending));
      if (st != fmi2OK) {
        ++non_ok;
        std::lock_guard<std::mutex> l(sink.mutex);
        ASSERT_GT(sink.entries.size(), log_before) << "status " << st << " without a log message";
      }
    }
    for (auto& s : states) lib.fmi2FreeFMUstate(c, &s);
    sink.clear();
  }
  EXPECT_GT(non_ok, 1000) << "the sequence must exercise the error paths";
}

}  // namespace
}  // namespace fmi_layer_test
