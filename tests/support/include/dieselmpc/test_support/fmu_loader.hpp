// The tests' one FMU loader (tests/support): dlopen()s an FMU shared library like FMI Library does
// (RTLD_NOW | RTLD_LOCAL), resolves every FMI 2.0 function, and collects the FMU's log messages. For the
// tests of the FMI C API itself (fmi_layer, and each unit's FMU tests); tests of the master's use of FMUs
// go through master/import instead.
//
//   UnpackedFmu fmu(dir);                 // <dir>/binaries/linux64/<modelIdentifier>.so + modelDescription.xml
//   LogSink log;
//   auto cb = callbacks_for(&log);
//   fmi2Component c = fmu.lib.fmi2Instantiate("x", fmi2CoSimulation, fmu.guid().c_str(),
//                                             fmu.resource_uri().c_str(), &cb, fmi2False, fmi2False);
#pragma once

#include <dlfcn.h>

#include <cstdarg>
#include <cstdio>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

#include "dieselmpc/md/model_description.hpp"
#include "dieselmpc/md/xml_io.hpp"
#include "fmi2/fmi2FunctionTypes.h"

namespace dieselmpc::test_support {

struct LogEntry {
  std::string instance;
  fmi2Status status;
  std::string category;
  std::string message;
};

// Passed as componentEnvironment; thread-safe so parallel instances can share one.
struct LogSink {
  std::mutex mutex;
  std::vector<LogEntry> entries;

  bool contains(const std::string& needle) {
    std::lock_guard<std::mutex> lock(mutex);
    for (const auto& e : entries)
      if (e.message.find(needle) != std::string::npos) return true;
    return false;
  }
  std::size_t count_category(const std::string& cat) {
    std::lock_guard<std::mutex> lock(mutex);
    std::size_t n = 0;
    for (const auto& e : entries) n += e.category == cat;
    return n;
  }
  void clear() {
    std::lock_guard<std::mutex> lock(mutex);
    entries.clear();
  }
  std::string all() {
    std::lock_guard<std::mutex> lock(mutex);
    std::string s;
    for (const auto& e : entries) s += "[" + e.category + "] " + e.message + "\n";
    return s;
  }
};

inline void log_callback(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                         fmi2String category, fmi2String message, ...) {
  char buf[4096];
  va_list ap;
  va_start(ap, message);
  std::vsnprintf(buf, sizeof buf, message, ap);
  va_end(ap);
  auto* sink = static_cast<LogSink*>(env);
  if (sink == nullptr) return;
  std::lock_guard<std::mutex> lock(sink->mutex);
  sink->entries.push_back({instance ? instance : "", status, category ? category : "", buf});
}

class Fmi2Library {
 public:
  explicit Fmi2Library(const std::string& so_path) {
    handle_ = dlopen(so_path.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (handle_ == nullptr) throw std::runtime_error("dlopen " + so_path + ": " + dlerror());
#define FMI_LAYER_RESOLVE(name) name = reinterpret_cast<name##TYPE*>(resolve(#name))
    FMI_LAYER_RESOLVE(fmi2GetTypesPlatform);
    FMI_LAYER_RESOLVE(fmi2GetVersion);
    FMI_LAYER_RESOLVE(fmi2SetDebugLogging);
    FMI_LAYER_RESOLVE(fmi2Instantiate);
    FMI_LAYER_RESOLVE(fmi2FreeInstance);
    FMI_LAYER_RESOLVE(fmi2SetupExperiment);
    FMI_LAYER_RESOLVE(fmi2EnterInitializationMode);
    FMI_LAYER_RESOLVE(fmi2ExitInitializationMode);
    FMI_LAYER_RESOLVE(fmi2Terminate);
    FMI_LAYER_RESOLVE(fmi2Reset);
    FMI_LAYER_RESOLVE(fmi2GetReal);
    FMI_LAYER_RESOLVE(fmi2GetInteger);
    FMI_LAYER_RESOLVE(fmi2GetBoolean);
    FMI_LAYER_RESOLVE(fmi2GetString);
    FMI_LAYER_RESOLVE(fmi2SetReal);
    FMI_LAYER_RESOLVE(fmi2SetInteger);
    FMI_LAYER_RESOLVE(fmi2SetBoolean);
    FMI_LAYER_RESOLVE(fmi2SetString);
    FMI_LAYER_RESOLVE(fmi2GetFMUstate);
    FMI_LAYER_RESOLVE(fmi2SetFMUstate);
    FMI_LAYER_RESOLVE(fmi2FreeFMUstate);
    FMI_LAYER_RESOLVE(fmi2SerializedFMUstateSize);
    FMI_LAYER_RESOLVE(fmi2SerializeFMUstate);
    FMI_LAYER_RESOLVE(fmi2DeSerializeFMUstate);
    FMI_LAYER_RESOLVE(fmi2GetDirectionalDerivative);
    FMI_LAYER_RESOLVE(fmi2SetRealInputDerivatives);
    FMI_LAYER_RESOLVE(fmi2GetRealOutputDerivatives);
    FMI_LAYER_RESOLVE(fmi2DoStep);
    FMI_LAYER_RESOLVE(fmi2CancelStep);
    FMI_LAYER_RESOLVE(fmi2GetStatus);
    FMI_LAYER_RESOLVE(fmi2GetRealStatus);
    FMI_LAYER_RESOLVE(fmi2GetIntegerStatus);
    FMI_LAYER_RESOLVE(fmi2GetBooleanStatus);
    FMI_LAYER_RESOLVE(fmi2GetStringStatus);
    FMI_LAYER_RESOLVE(fmi2SetTime);
    FMI_LAYER_RESOLVE(fmi2EnterEventMode);
#undef FMI_LAYER_RESOLVE
  }
  ~Fmi2Library() {
    if (handle_) dlclose(handle_);
  }
  Fmi2Library(const Fmi2Library&) = delete;
  Fmi2Library& operator=(const Fmi2Library&) = delete;

  fmi2GetTypesPlatformTYPE* fmi2GetTypesPlatform;
  fmi2GetVersionTYPE* fmi2GetVersion;
  fmi2SetDebugLoggingTYPE* fmi2SetDebugLogging;
  fmi2InstantiateTYPE* fmi2Instantiate;
  fmi2FreeInstanceTYPE* fmi2FreeInstance;
  fmi2SetupExperimentTYPE* fmi2SetupExperiment;
  fmi2EnterInitializationModeTYPE* fmi2EnterInitializationMode;
  fmi2ExitInitializationModeTYPE* fmi2ExitInitializationMode;
  fmi2TerminateTYPE* fmi2Terminate;
  fmi2ResetTYPE* fmi2Reset;
  fmi2GetRealTYPE* fmi2GetReal;
  fmi2GetIntegerTYPE* fmi2GetInteger;
  fmi2GetBooleanTYPE* fmi2GetBoolean;
  fmi2GetStringTYPE* fmi2GetString;
  fmi2SetRealTYPE* fmi2SetReal;
  fmi2SetIntegerTYPE* fmi2SetInteger;
  fmi2SetBooleanTYPE* fmi2SetBoolean;
  fmi2SetStringTYPE* fmi2SetString;
  fmi2GetFMUstateTYPE* fmi2GetFMUstate;
  fmi2SetFMUstateTYPE* fmi2SetFMUstate;
  fmi2FreeFMUstateTYPE* fmi2FreeFMUstate;
  fmi2SerializedFMUstateSizeTYPE* fmi2SerializedFMUstateSize;
  fmi2SerializeFMUstateTYPE* fmi2SerializeFMUstate;
  fmi2DeSerializeFMUstateTYPE* fmi2DeSerializeFMUstate;
  fmi2GetDirectionalDerivativeTYPE* fmi2GetDirectionalDerivative;
  fmi2SetRealInputDerivativesTYPE* fmi2SetRealInputDerivatives;
  fmi2GetRealOutputDerivativesTYPE* fmi2GetRealOutputDerivatives;
  fmi2DoStepTYPE* fmi2DoStep;
  fmi2CancelStepTYPE* fmi2CancelStep;
  fmi2GetStatusTYPE* fmi2GetStatus;
  fmi2GetRealStatusTYPE* fmi2GetRealStatus;
  fmi2GetIntegerStatusTYPE* fmi2GetIntegerStatus;
  fmi2GetBooleanStatusTYPE* fmi2GetBooleanStatus;
  fmi2GetStringStatusTYPE* fmi2GetStringStatus;
  fmi2SetTimeTYPE* fmi2SetTime;
  fmi2EnterEventModeTYPE* fmi2EnterEventMode;

 private:
  void* resolve(const char* name) {
    void* p = dlsym(handle_, name);
    if (p == nullptr) throw std::runtime_error(std::string("missing symbol ") + name);
    return p;
  }
  void* handle_ = nullptr;
};

inline fmi2CallbackFunctions callbacks_for(LogSink* sink) {
  return fmi2CallbackFunctions{log_callback, nullptr, nullptr, nullptr, sink};
}

// An unpacked FMU: its library bound by Fmi2Library and its model description parsed (GUID, value references).
class UnpackedFmu {
 public:
  explicit UnpackedFmu(std::string dir)
      : dir_(std::move(dir)), md_(md::parse_model_description_file(dir_ + "/modelDescription.xml")),
        lib(dir_ + "/binaries/linux64/" + model_identifier(md_) + ".so") {}
  UnpackedFmu(const UnpackedFmu&) = delete;
  UnpackedFmu& operator=(const UnpackedFmu&) = delete;

  const std::string& dir() const { return dir_; }
  const md::ModelDescription& md() const { return md_; }
  const std::string& guid() const { return md_.guid; }
  std::string resource_uri() const { return "file://" + dir_ + "/resources/"; }
  const md::ScalarVariable* find(const std::string& name) const {
    for (const auto& v : md_.variables)
      if (v.name == name) return &v;
    return nullptr;
  }
  const md::ScalarVariable& var(const std::string& name) const {
    if (const auto* v = find(name)) return *v;
    throw std::runtime_error(md_.model_name + " has no variable " + name);
  }
  fmi2ValueReference vr(const std::string& name) const { return var(name).value_reference; }

 private:
  static std::string model_identifier(const md::ModelDescription& m) {
    if (!m.co_simulation) throw std::runtime_error(m.model_name + ": no CoSimulation element");
    return m.co_simulation->model_identifier;
  }
  std::string dir_;
  md::ModelDescription md_;

 public:
  Fmi2Library lib;
};

}  // namespace dieselmpc::test_support
