#pragma once
// These tests' view of an FMU: the tests' one loader (tests/support) for an unpacked FMU, instantiate,
// get/set Reals by name, step.
#include <gtest/gtest.h>

#include <cstdarg>
#include <cstdio>
#include <limits>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>

#include "dieselmpc/md/model_description.hpp"
#include "dieselmpc/test_support/fmu_loader.hpp"
#include "fmi2/fmi2FunctionTypes.h"

namespace dieselmpc::emissionsphysics::testing {

struct FmuLog {
  std::mutex m;
  std::string text;
};

inline void fmu_logger(fmi2ComponentEnvironment env, fmi2String, fmi2Status, fmi2String category, fmi2String msg,
                       ...) {
  char buf[4096];
  va_list ap;
  va_start(ap, msg);
  std::vsnprintf(buf, sizeof buf, msg, ap);
  va_end(ap);
  auto* log = static_cast<FmuLog*>(env);
  std::lock_guard<std::mutex> lock(log->m);
  log->text += std::string("[") + (category ? category : "") + "] " + buf + "\n";
}

// One loaded FMU binary and its model description (load once per process, share between instances): the
// tests' one loader (tests/support), with the few functions these tests call under short names.
class FmuLibrary {
 public:
  FmuLibrary(std::string unpacked_dir, const std::string& model_identifier) : fmu_(std::move(unpacked_dir)) {
    if (!fmu_.md().co_simulation || fmu_.md().co_simulation->model_identifier != model_identifier)
      throw std::runtime_error(fmu_.dir() + ": not the FMU " + model_identifier);
    const auto& l = fmu_.lib;
    instantiate = l.fmi2Instantiate;
    free_instance = l.fmi2FreeInstance;
    setup = l.fmi2SetupExperiment;
    enter_init = l.fmi2EnterInitializationMode;
    exit_init = l.fmi2ExitInitializationMode;
    set_real = l.fmi2SetReal;
    get_real = l.fmi2GetReal;
    set_boolean = l.fmi2SetBoolean;
    do_step = l.fmi2DoStep;
  }
  FmuLibrary(const FmuLibrary&) = delete;
  FmuLibrary& operator=(const FmuLibrary&) = delete;

  const md::ModelDescription& md() const { return fmu_.md(); }
  const std::string& dir() const { return fmu_.dir(); }
  const md::ScalarVariable* find(const std::string& name) const { return fmu_.find(name); }
  const md::ScalarVariable& var(const std::string& name) const { return fmu_.var(name); }

  fmi2InstantiateTYPE* instantiate;
  fmi2FreeInstanceTYPE* free_instance;
  fmi2SetupExperimentTYPE* setup;
  fmi2EnterInitializationModeTYPE* enter_init;
  fmi2ExitInitializationModeTYPE* exit_init;
  fmi2SetRealTYPE* set_real;
  fmi2GetRealTYPE* get_real;
  fmi2SetBooleanTYPE* set_boolean;
  fmi2DoStepTYPE* do_step;

 private:
  test_support::UnpackedFmu fmu_;
};

class FmuInstance {
 public:
  FmuInstance(FmuLibrary& lib, const std::string& name) : lib_(lib) {
    cb_ = std::make_unique<fmi2CallbackFunctions>(
        fmi2CallbackFunctions{fmu_logger, nullptr, nullptr, nullptr, &log_});
    const std::string uri = "file://" + lib.dir() + "/resources/";
    c_ = lib.instantiate(name.c_str(), fmi2CoSimulation, lib.md().guid.c_str(), uri.c_str(), cb_.get(), fmi2False,
                         fmi2False);
    if (!c_) throw std::runtime_error("fmi2Instantiate failed: " + log_.text);
  }
  ~FmuInstance() { lib_.free_instance(c_); }
  FmuInstance(const FmuInstance&) = delete;
  FmuInstance& operator=(const FmuInstance&) = delete;

  void setup_and_enter(double t0 = 0) {
    ASSERT_EQ(lib_.setup(c_, fmi2False, 0, t0, fmi2False, 0), fmi2OK) << log_.text;
    ASSERT_EQ(lib_.enter_init(c_), fmi2OK) << log_.text;
  }
  void exit_init() { ASSERT_EQ(lib_.exit_init(c_), fmi2OK) << log_.text; }
  void initialize() {
    setup_and_enter();
    exit_init();
  }
  fmi2Status set(const std::string& n, double v) {
    const fmi2ValueReference vr = lib_.var(n).value_reference;
    return lib_.set_real(c_, &vr, 1, &v);
  }
  fmi2Status set_bool(const std::string& n, bool b) {
    const fmi2ValueReference vr = lib_.var(n).value_reference;
    const fmi2Boolean v = b ? fmi2True : fmi2False;
    return lib_.set_boolean(c_, &vr, 1, &v);
  }
  double get(const std::string& n) {
    const fmi2ValueReference vr = lib_.var(n).value_reference;
    double v = std::numeric_limits<double>::quiet_NaN();
    EXPECT_EQ(lib_.get_real(c_, &vr, 1, &v), fmi2OK) << n << ": " << log_.text;
    return v;
  }
  fmi2Status step(double t, double h) { return lib_.do_step(c_, t, h, fmi2True); }
  FmuLog log_;

 private:
  FmuLibrary& lib_;
  std::unique_ptr<fmi2CallbackFunctions> cb_;
  fmi2Component c_;
};

}  // namespace dieselmpc::emissionsphysics::testing
