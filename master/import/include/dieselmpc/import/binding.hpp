// Binding to an FMU's shared library: dlopen (RTLD_NOW | RTLD_LOCAL) and every FMI 2.0
// Co-Simulation function resolved by name.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "fmi2/fmi2Functions.h"

namespace dieselmpc::master {

struct Fmi2Api {
  fmi2GetTypesPlatformTYPE* getTypesPlatform = nullptr;
  fmi2GetVersionTYPE* getVersion = nullptr;
  fmi2SetDebugLoggingTYPE* setDebugLogging = nullptr;
  fmi2InstantiateTYPE* instantiate = nullptr;
  fmi2FreeInstanceTYPE* freeInstance = nullptr;
  fmi2SetupExperimentTYPE* setupExperiment = nullptr;
  fmi2EnterInitializationModeTYPE* enterInitializationMode = nullptr;
  fmi2ExitInitializationModeTYPE* exitInitializationMode = nullptr;
  fmi2TerminateTYPE* terminate = nullptr;
  fmi2ResetTYPE* reset = nullptr;
  fmi2GetRealTYPE* getReal = nullptr;
  fmi2GetIntegerTYPE* getInteger = nullptr;
  fmi2GetBooleanTYPE* getBoolean = nullptr;
  fmi2GetStringTYPE* getString = nullptr;
  fmi2SetRealTYPE* setReal = nullptr;
  fmi2SetIntegerTYPE* setInteger = nullptr;
  fmi2SetBooleanTYPE* setBoolean = nullptr;
  fmi2SetStringTYPE* setString = nullptr;
  fmi2GetFMUstateTYPE* getFMUstate = nullptr;
  fmi2SetFMUstateTYPE* setFMUstate = nullptr;
  fmi2FreeFMUstateTYPE* freeFMUstate = nullptr;
  fmi2SerializedFMUstateSizeTYPE* serializedFMUstateSize = nullptr;
  fmi2SerializeFMUstateTYPE* serializeFMUstate = nullptr;
  fmi2DeSerializeFMUstateTYPE* deSerializeFMUstate = nullptr;
  fmi2GetDirectionalDerivativeTYPE* getDirectionalDerivative = nullptr;
  fmi2SetRealInputDerivativesTYPE* setRealInputDerivatives = nullptr;
  fmi2GetRealOutputDerivativesTYPE* getRealOutputDerivatives = nullptr;
  fmi2DoStepTYPE* doStep = nullptr;
  fmi2CancelStepTYPE* cancelStep = nullptr;
  fmi2GetStatusTYPE* getStatus = nullptr;
  fmi2GetRealStatusTYPE* getRealStatus = nullptr;
  fmi2GetIntegerStatusTYPE* getIntegerStatus = nullptr;
  fmi2GetBooleanStatusTYPE* getBooleanStatus = nullptr;
  fmi2GetStringStatusTYPE* getStringStatus = nullptr;
};

// The 34 function names a Co-Simulation FMU must export (FMI 2.0, sections 2.1 and 4.2).
const std::vector<std::string>& fmi2_cs_function_names();

class SharedLibrary {
public:
  // dlopen with RTLD_NOW | RTLD_LOCAL. Throws ImportError with dlerror() text on failure.
  explicit SharedLibrary(const std::filesystem::path& file);
  ~SharedLibrary();
  SharedLibrary(const SharedLibrary&) = delete;
  SharedLibrary& operator=(const SharedLibrary&) = delete;
  void* symbol(const char* name) const;  // nullptr when absent
  const std::filesystem::path& path() const { return path_; }

  // Names of the mandatory functions the library does not export (empty = complete).
  std::vector<std::string> missing_functions() const;
  // All 34 functions; throws ImportError naming every missing one.
  Fmi2Api bind() const;

private:
  std::filesystem::path path_;
  void* handle_ = nullptr;
};

}  // namespace dieselmpc::master
