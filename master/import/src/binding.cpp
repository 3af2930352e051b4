#include "dieselmpc/import/binding.hpp"

#include <dlfcn.h>

#include "dieselmpc/import/archive.hpp"

namespace dieselmpc::master {

const std::vector<std::string>& fmi2_cs_function_names() {
  static const std::vector<std::string> names{DIESELMPC_FMI2_CS_FUNCTION_NAMES};
  return names;
}

SharedLibrary::SharedLibrary(const std::filesystem::path& file) : path_(file) {
  if (!std::filesystem::exists(file)) throw ImportError(file.string() + ": shared library not found");
  handle_ = ::dlopen(file.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (!handle_) {
    const char* e = ::dlerror();
    throw ImportError(file.string() + ": cannot load the shared library: " + (e ? e : "unknown dlopen error"));
  }
}

SharedLibrary::~SharedLibrary() {
  if (handle_) ::dlclose(handle_);
}

void* SharedLibrary::symbol(const char* name) const { return ::dlsym(handle_, name); }

std::vector<std::string> SharedLibrary::missing_functions() const {
  std::vector<std::string> missing;
  for (const auto& n : fmi2_cs_function_names())
    if (!symbol(n.c_str())) missing.push_back(n);
  return missing;
}

Fmi2Api SharedLibrary::bind() const {
  auto missing = missing_functions();
  if (!missing.empty()) {
    std::string list;
    for (const auto& m : missing) list += (list.empty() ? "" : ", ") + m;
    throw ImportError(path_.string() + ": missing mandatory FMI 2.0 Co-Simulation function" +
                      (missing.size() > 1 ? "s: " : ": ") + list);
  }
  Fmi2Api a;
  auto get = [this](auto& fn, const char* name) { fn = reinterpret_cast<std::remove_reference_t<decltype(fn)>>(symbol(name)); };
  get(a.getTypesPlatform, "fmi2GetTypesPlatform");
  get(a.getVersion, "fmi2GetVersion");
  get(a.setDebugLogging, "fmi2SetDebugLogging");
  get(a.instantiate, "fmi2Instantiate");
  get(a.freeInstance, "fmi2FreeInstance");
  get(a.setupExperiment, "fmi2SetupExperiment");
  get(a.enterInitializationMode, "fmi2EnterInitializationMode");
  get(a.exitInitializationMode, "fmi2ExitInitializationMode");
  get(a.terminate, "fmi2Terminate");
  get(a.reset, "fmi2Reset");
  get(a.getReal, "fmi2GetReal");
  get(a.getInteger, "fmi2GetInteger");
  get(a.getBoolean, "fmi2GetBoolean");
  get(a.getString, "fmi2GetString");
  get(a.setReal, "fmi2SetReal");
  get(a.setInteger, "fmi2SetInteger");
  get(a.setBoolean, "fmi2SetBoolean");
  get(a.setString, "fmi2SetString");
  get(a.getFMUstate, "fmi2GetFMUstate");
  get(a.setFMUstate, "fmi2SetFMUstate");
  get(a.freeFMUstate, "fmi2FreeFMUstate");
  get(a.serializedFMUstateSize, "fmi2SerializedFMUstateSize");
  get(a.serializeFMUstate, "fmi2SerializeFMUstate");
  get(a.deSerializeFMUstate, "fmi2DeSerializeFMUstate");
  get(a.getDirectionalDerivative, "fmi2GetDirectionalDerivative");
  get(a.setRealInputDerivatives, "fmi2SetRealInputDerivatives");
  get(a.getRealOutputDerivatives, "fmi2GetRealOutputDerivatives");
  get(a.doStep, "fmi2DoStep");
  get(a.cancelStep, "fmi2CancelStep");
  get(a.getStatus, "fmi2GetStatus");
  get(a.getRealStatus, "fmi2GetRealStatus");
  get(a.getIntegerStatus, "fmi2GetIntegerStatus");
  get(a.getBooleanStatus, "fmi2GetBooleanStatus");
  get(a.getStringStatus, "fmi2GetStringStatus");
  return a;
}

}  // namespace dieselmpc::master
