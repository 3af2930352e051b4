// The exported FMI 2.0 functions: argument checks that need no instance, exception barrier,
// and dispatch to Instance. The only process-wide state is the set of live components (below).
#include <cstdint>
#include <exception>
#include <memory>
#include <mutex>
#include <new>
#include <string>
#include <unordered_set>

#include "dieselmpc/fmu/adapter.hpp"
#include "fmi2/fmi2Functions.h"
#include "instance.hpp"

namespace __gnu_cxx {
void __freeres();  // libstdc++ (eh_alloc.cc): frees the emergency exception pool
}

using dieselmpc::fmu::FmuState;
using dieselmpc::fmu::Instance;

namespace {

// The fmi2Component handed to the importer. The magic word catches the most common misuse
// (a freed or foreign pointer) with a clean fmi2Error in most cases instead of a crash.
constexpr std::uint64_t kComponentMagic = 0x444d5043464d5532ULL;  // "DMPCFMU2"
struct Component {
  std::uint64_t magic = kComponentMagic;
  std::unique_ptr<Instance> instance;
};

// The components fmi2Instantiate handed out and fmi2FreeInstance has not freed. Looking a pointer up
// here before reading it means a freed (double fmi2FreeInstance) or foreign pointer is refused
// without touching its memory; the magic word alone had to read freed memory to decide.
std::mutex live_mutex;
std::unordered_set<const void*>& live_components() {
  static std::unordered_set<const void*> live;
  return live;
}

Instance* instance_of(fmi2Component c) {
  {
    std::lock_guard<std::mutex> lock(live_mutex);
    if (c == nullptr || live_components().count(c) == 0) return nullptr;
  }
  auto* comp = static_cast<Component*>(c);
  if (comp->magic != kComponentMagic || !comp->instance) return nullptr;
  return comp->instance.get();
}

template <typename F>
fmi2Status guarded(fmi2Component c, const char* fn, F&& body) {
  Instance* inst = instance_of(c);
  if (inst == nullptr) return fmi2Error;  // no instance: no logger to report through
  if (inst->state() == FmuState::fatal) {
    inst->logger().fatal(std::string(fn) + ": the instance is in the fatal state; only "
                         "fmi2FreeInstance is possible");
    return fmi2Fatal;
  }
  try {
    return body(*inst);
  } catch (const std::bad_alloc&) {
    return inst->fatal(fn, "out of memory");
  } catch (const std::exception& e) {
    return inst->fail(fn, e.what());
  } catch (...) {
    return inst->fail(fn, "unknown exception");
  }
}

fmi2Status not_supported(fmi2Component c, const char* fn, const char* why) {
  return guarded(c, fn, [&](Instance& i) { return i.fail(fn, why); });
}

constexpr const char* kModelExchangeOnly =
    "a Model Exchange function, not available: this FMU implements Co-Simulation only";

void log_instantiate_error(const fmi2CallbackFunctions* f, fmi2String name, const std::string& m) {
  dieselmpc::fmu::Logger log(f->logger, f->componentEnvironment, name ? name : "");
  log.error("fmi2Instantiate: " + m);
}

// libstdc++, linked statically into every FMU, allocates a 72 704-byte emergency exception pool when
// the library is loaded and never frees it: each dlopen/dlclose of an FMU leaked it (LeakSanitizer
// reported it on every load). __freeres() is libstdc++'s own hook for releasing it; called when the
// library is unloaded (or the process ends), after which nothing of this library runs.
__attribute__((destructor)) void free_libstdcxx_emergency_pool() { __gnu_cxx::__freeres(); }

}  // namespace

fmi2Component dieselmpc::fmu::instantiate(UnitFactory factory, fmi2String instanceName, fmi2Type fmuType,
                                          fmi2String fmuGUID, fmi2String fmuResourceLocation,
                                          const fmi2CallbackFunctions* functions, fmi2Boolean visible,
                                          fmi2Boolean loggingOn) {
  // Without a logger there is no way to explain a failure; the standard requires one.
  if (functions == nullptr || functions->logger == nullptr) return nullptr;
  try {
    if (instanceName == nullptr || instanceName[0] == '\0') {
      log_instantiate_error(functions, instanceName, "instanceName is NULL or empty");
      return nullptr;
    }
    if (fmuType != fmi2CoSimulation) {
      log_instantiate_error(functions, instanceName,
                            "this FMU supports Co-Simulation only (fmuType must be "
                            "fmi2CoSimulation)");
      return nullptr;
    }
    if (fmuGUID == nullptr) {
      log_instantiate_error(functions, instanceName, "fmuGUID is NULL");
      return nullptr;
    }
    auto comp = std::make_unique<Component>();
    comp->instance = std::make_unique<Instance>(
        factory, instanceName, fmuResourceLocation ? fmuResourceLocation : "", *functions,
        loggingOn != fmi2False);
    if (comp->instance->guid() != fmuGUID) {
      log_instantiate_error(functions, instanceName,
                            std::string("GUID mismatch: the model description says '") + fmuGUID +
                                "', this binary is '" + comp->instance->guid() +
                                "' (modelDescription.xml and binary are from different builds)");
      return nullptr;
    }
    comp->instance->logger().event("fmi2Instantiate: GUID " + comp->instance->guid());
    std::lock_guard<std::mutex> lock(live_mutex);
    live_components().insert(comp.get());
    return comp.release();
  } catch (const std::exception& e) {
    log_instantiate_error(functions, instanceName, e.what());
  } catch (...) {
    log_instantiate_error(functions, instanceName, "unknown exception");
  }
  return nullptr;
}

extern "C" {

const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }

void fmi2FreeInstance(fmi2Component c) {
  auto* comp = static_cast<Component*>(c);
  if (instance_of(c) == nullptr) return;
  {
    std::lock_guard<std::mutex> lock(live_mutex);
    live_components().erase(c);
  }
  try {
    comp->magic = 0;
    delete comp;
  } catch (...) {
    // A destructor that throws must not escape into the importer.
  }
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                               const fmi2String categories[]) {
  return guarded(c, "fmi2SetDebugLogging",
                 [&](Instance& i) { return i.set_debug_logging(on, n, categories); });
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
  return guarded(c, "fmi2SetupExperiment", [&](Instance& i) {
    return i.setup_experiment(toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime);
  });
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
  return guarded(c, "fmi2EnterInitializationMode",
                 [](Instance& i) { return i.enter_initialization_mode(); });
}
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
  return guarded(c, "fmi2ExitInitializationMode",
                 [](Instance& i) { return i.exit_initialization_mode(); });
}
fmi2Status fmi2Terminate(fmi2Component c) {
  return guarded(c, "fmi2Terminate", [](Instance& i) { return i.terminate(); });
}
fmi2Status fmi2Reset(fmi2Component c) {
  return guarded(c, "fmi2Reset", [](Instance& i) { return i.reset(); });
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
  return guarded(c, "fmi2GetReal", [&](Instance& i) { return i.get_real(vr, n, v); });
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          fmi2Integer v[]) {
  return guarded(c, "fmi2GetInteger", [&](Instance& i) { return i.get_integer(vr, n, v); });
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          fmi2Boolean v[]) {
  return guarded(c, "fmi2GetBoolean", [&](Instance& i) { return i.get_boolean(vr, n, v); });
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         fmi2String v[]) {
  return guarded(c, "fmi2GetString", [&](Instance& i) { return i.get_string(vr, n, v); });
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       const fmi2Real v[]) {
  return guarded(c, "fmi2SetReal", [&](Instance& i) { return i.set_real(vr, n, v); });
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Integer v[]) {
  return guarded(c, "fmi2SetInteger", [&](Instance& i) { return i.set_integer(vr, n, v); });
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Boolean v[]) {
  return guarded(c, "fmi2SetBoolean", [&](Instance& i) { return i.set_boolean(vr, n, v); });
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         const fmi2String v[]) {
  return guarded(c, "fmi2SetString", [&](Instance& i) { return i.set_string(vr, n, v); });
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* s) {
  return guarded(c, "fmi2GetFMUstate", [&](Instance& i) { return i.get_fmu_state(s); });
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
  return guarded(c, "fmi2SetFMUstate", [&](Instance& i) { return i.set_fmu_state(s); });
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* s) {
  return guarded(c, "fmi2FreeFMUstate", [&](Instance& i) { return i.free_fmu_state(s); });
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t* size) {
  return guarded(c, "fmi2SerializedFMUstateSize",
                 [&](Instance& i) { return i.serialized_size(s, size); });
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte out[], size_t size) {
  return guarded(c, "fmi2SerializeFMUstate",
                 [&](Instance& i) { return i.serialize(s, out, size); });
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte in[], size_t size,
                                   fmi2FMUstate* s) {
  return guarded(c, "fmi2DeSerializeFMUstate",
                 [&](Instance& i) { return i.deserialize(in, size, s); });
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference[], size_t,
                                        const fmi2ValueReference[], size_t, const fmi2Real[],
                                        fmi2Real[]) {
  return not_supported(c, "fmi2GetDirectionalDerivative",
                       "not provided (providesDirectionalDerivative=false)");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference[], size_t,
                                       const fmi2Integer[], const fmi2Real[]) {
  return not_supported(c, "fmi2SetRealInputDerivatives",
                       "not supported (canInterpolateInputs=false)");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference[], size_t,
                                        const fmi2Integer[], fmi2Real[]) {
  return not_supported(c, "fmi2GetRealOutputDerivatives",
                       "not supported (maxOutputDerivativeOrder=0)");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePrior) {
  return guarded(c, "fmi2DoStep", [&](Instance& i) { return i.do_step(t, h, noSetFMUStatePrior); });
}
fmi2Status fmi2CancelStep(fmi2Component c) {
  return not_supported(c, "fmi2CancelStep",
                       "no step is in progress (fmi2DoStep never returns fmi2Pending; "
                       "canRunAsynchronuously=false)");
}
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status* v) {
  return guarded(c, "fmi2GetStatus", [&](Instance& i) { return i.get_status(k, v); });
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real* v) {
  return guarded(c, "fmi2GetRealStatus", [&](Instance& i) { return i.get_real_status(k, v); });
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer* v) {
  return guarded(c, "fmi2GetIntegerStatus",
                 [&](Instance& i) { return i.get_integer_status(k, v); });
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean* v) {
  return guarded(c, "fmi2GetBooleanStatus",
                 [&](Instance& i) { return i.get_boolean_status(k, v); });
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String* v) {
  return guarded(c, "fmi2GetStringStatus",
                 [&](Instance& i) { return i.get_string_status(k, v); });
}

// Model Exchange functions: exported so that loaders resolving the whole API find them, and
// answered with fmi2Error (this FMU declares no <ModelExchange> element).
FMI2_Export fmi2EnterEventModeTYPE fmi2EnterEventMode;
FMI2_Export fmi2NewDiscreteStatesTYPE fmi2NewDiscreteStates;
FMI2_Export fmi2EnterContinuousTimeModeTYPE fmi2EnterContinuousTimeMode;
FMI2_Export fmi2CompletedIntegratorStepTYPE fmi2CompletedIntegratorStep;
FMI2_Export fmi2SetTimeTYPE fmi2SetTime;
FMI2_Export fmi2SetContinuousStatesTYPE fmi2SetContinuousStates;
FMI2_Export fmi2GetDerivativesTYPE fmi2GetDerivatives;
FMI2_Export fmi2GetEventIndicatorsTYPE fmi2GetEventIndicators;
FMI2_Export fmi2GetContinuousStatesTYPE fmi2GetContinuousStates;
FMI2_Export fmi2GetNominalsOfContinuousStatesTYPE fmi2GetNominalsOfContinuousStates;

fmi2Status fmi2EnterEventMode(fmi2Component c) { return not_supported(c, "fmi2EnterEventMode", kModelExchangeOnly); }
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo*) { return not_supported(c, "fmi2NewDiscreteStates", kModelExchangeOnly); }
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { return not_supported(c, "fmi2EnterContinuousTimeMode", kModelExchangeOnly); }
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean, fmi2Boolean*, fmi2Boolean*) { return not_supported(c, "fmi2CompletedIntegratorStep", kModelExchangeOnly); }
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real) { return not_supported(c, "fmi2SetTime", kModelExchangeOnly); }
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real[], size_t) { return not_supported(c, "fmi2SetContinuousStates", kModelExchangeOnly); }
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real[], size_t) { return not_supported(c, "fmi2GetDerivatives", kModelExchangeOnly); }
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real[], size_t) { return not_supported(c, "fmi2GetEventIndicators", kModelExchangeOnly); }
fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real[], size_t) { return not_supported(c, "fmi2GetContinuousStates", kModelExchangeOnly); }
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real[], size_t) { return not_supported(c, "fmi2GetNominalsOfContinuousStates", kModelExchangeOnly); }

}  // extern "C"
