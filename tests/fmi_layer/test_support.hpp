// Shared helpers for the fmi_layer tests: the fixture FMU's paths, GUID and value references
// (read from its generated modelDescription.xml, never hard-coded), and an RAII instance.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "dieselmpc/md/xml_io.hpp"
#include "fmi_layer_config.hpp"
#include "dieselmpc/test_support/fmu_loader.hpp"

namespace fmi_layer_test {

using namespace dieselmpc::test_support;  // the tests' one FMU loader (tests/support)

inline std::string fixture_so() {
  return std::string(kFixtureDir) + "/binaries/linux64/FixtureLag.so";
}
inline std::string fixture_resources_dir() { return std::string(kFixtureDir) + "/resources"; }
inline std::string fixture_resources_uri() { return "file://" + fixture_resources_dir() + "/"; }

inline const dieselmpc::md::ModelDescription& fixture_md() {
  static const auto md = dieselmpc::md::parse_model_description_file(
      std::string(kFixtureDir) + "/modelDescription.xml");
  return md;
}
inline std::string fixture_guid() { return fixture_md().guid; }
inline fmi2ValueReference vr(const std::string& name) {
  for (const auto& v : fixture_md().variables)
    if (v.name == name) return v.value_reference;
  throw std::runtime_error("fixture has no variable " + name);
}

inline Fmi2Library& fixture_lib() {
  static Fmi2Library lib(fixture_so());
  return lib;
}

// The closed-form answer: y' = (K_eff u - y)/T under zero-order hold, exact for any step.
inline double lag_exact(double y0, double target, double T_s, double h_s) {
  return target + (y0 - target) * std::exp(-h_s / T_s);
}
constexpr double kGainScale = 1.25;  // tests/fmi_layer/fixture/fixture_lag.txt

class Instance {
 public:
  Instance(Fmi2Library& lib, LogSink& sink, const std::string& name = "lag",
           const std::string& uri = fixture_resources_uri(), const std::string& guid = fixture_guid(),
           bool logging_on = false)
      : lib_(lib), cb_(callbacks_for(&sink)) {
    c_ = lib_.fmi2Instantiate(name.c_str(), fmi2CoSimulation, guid.c_str(), uri.c_str(), &cb_,
                              fmi2False, logging_on ? fmi2True : fmi2False);
  }
  ~Instance() {
    if (c_) lib_.fmi2FreeInstance(c_);
  }
  Instance(const Instance&) = delete;
  Instance& operator=(const Instance&) = delete;

  fmi2Component get() const { return c_; }
  explicit operator bool() const { return c_ != nullptr; }

  fmi2Status set_real(const std::string& n, double v) {
    const fmi2ValueReference r = vr(n);
    return lib_.fmi2SetReal(c_, &r, 1, &v);
  }
  fmi2Status set_bool(const std::string& n, bool v) {
    const fmi2ValueReference r = vr(n);
    const fmi2Boolean b = v ? fmi2True : fmi2False;
    return lib_.fmi2SetBoolean(c_, &r, 1, &b);
  }
  fmi2Status set_int(const std::string& n, int v) {
    const fmi2ValueReference r = vr(n);
    return lib_.fmi2SetInteger(c_, &r, 1, &v);
  }
  fmi2Status set_string(const std::string& n, const char* v) {
    const fmi2ValueReference r = vr(n);
    return lib_.fmi2SetString(c_, &r, 1, &v);
  }
  double real(const std::string& n) {
    const fmi2ValueReference r = vr(n);
    double v = std::nan("");
    EXPECT_EQ(lib_.fmi2GetReal(c_, &r, 1, &v), fmi2OK) << "fmi2GetReal " << n;
    return v;
  }
  int integer(const std::string& n) {
    const fmi2ValueReference r = vr(n);
    int v = -1;
    EXPECT_EQ(lib_.fmi2GetInteger(c_, &r, 1, &v), fmi2OK) << "fmi2GetInteger " << n;
    return v;
  }
  // SetupExperiment + Enter/ExitInitializationMode.
  void initialize(double t0 = 0.0, bool stop_defined = false, double stop = 0.0) {
    ASSERT_EQ(lib_.fmi2SetupExperiment(c_, fmi2False, 0.0, t0, stop_defined ? fmi2True : fmi2False, stop), fmi2OK);
    ASSERT_EQ(lib_.fmi2EnterInitializationMode(c_), fmi2OK);
    ASSERT_EQ(lib_.fmi2ExitInitializationMode(c_), fmi2OK);
  }
  fmi2Status step(double t, double h) { return lib_.fmi2DoStep(c_, t, h, fmi2True); }

 private:
  Fmi2Library& lib_;
  fmi2CallbackFunctions cb_;
  fmi2Component c_ = nullptr;
};

// Steps n times with input u(k) and returns y after each step (exact bits).
template <typename InputFn>
std::vector<double> run_steps(Instance& inst, double t0, double h, int n, InputFn u_of_k) {
  std::vector<double> ys;
  double t = t0;
  for (int k = 0; k < n; ++k) {
    EXPECT_EQ(inst.set_real("u", u_of_k(k)), fmi2OK);
    EXPECT_EQ(inst.step(t, h), fmi2OK) << "step " << k;
    t += h;
    ys.push_back(inst.real("y"));
  }
  return ys;
}

}  // namespace fmi_layer_test
