// Units linked into this process, run through fmu/common's adapter and state machine exactly as their FMU
// runs them, without dlopen: a binary that links a unit's objects (the fmu_<ID>_unit object library, one
// per unit, any number of units) and the adapter (dieselmpc_fmu_adapter, without dieselmpc_fmu_export) gets
// the unit's FMI 2.0 function table from in_process_api and an Fmu of it from Fmu::in_process:
//
//   DIESELMPC_FMU_DECLARE_FACTORY(EmissionsPhysics)   // at namespace scope
//   auto fmu = Fmu::in_process(build/fmus/EmissionsPhysics,
//                              in_process_api<DIESELMPC_FMU_FACTORY(EmissionsPhysics)>(), "EmissionsPhysics.fmu");
//
// (the model description and the resources come from the unpacked FMU of the same unit). serve_in_process puts
// such Fmus in the place of FMU files wherever the process loads one (Fmu::load: systems, every pipeline step).
// Only calling in_process_api needs the adapter; including this header needs fmu/common's headers.
#pragma once

#include <filesystem>
#include <functional>
#include <memory>

#include "dieselmpc/fmu/adapter.hpp"
#include "dieselmpc/import/binding.hpp"
#include "dieselmpc/import/fmu.hpp"
#include "fmi2/fmi2Functions.h"

namespace dieselmpc::master {

// Answers an Fmu run in this process for an FMU file it serves, nullptr for any other (loaded as usual).
using InProcessProvider =
    std::function<std::shared_ptr<Fmu>(const std::filesystem::path& fmu_file, const LoadOptions& options)>;
// From now on Fmu::load (not isolated) asks `provider` first; an empty one ends that. Returns the previous
// provider (to put back). For test binaries that link units: set it while no other thread loads an FMU.
InProcessProvider serve_in_process(InProcessProvider provider);
// What the current provider answers for `fmu_file` (nullptr without one).
std::shared_ptr<Fmu> in_process_fmu(const std::filesystem::path& fmu_file, const LoadOptions& options);

namespace detail {
template <dieselmpc::fmu::UnitFactory Factory>
fmi2Component instantiate_in_process(fmi2String instance_name, fmi2Type type, fmi2String guid, fmi2String resources,
                                     const fmi2CallbackFunctions* functions, fmi2Boolean visible, fmi2Boolean logging) {
  return dieselmpc::fmu::instantiate(Factory, instance_name, type, guid, resources, functions, visible, logging);
}
}  // namespace detail

// The adapter's FMI 2.0 functions with fmi2Instantiate making the unit of `Factory`
// (DIESELMPC_FMU_FACTORY(<modelIdentifier>)); every other function serves all units of the process.
template <dieselmpc::fmu::UnitFactory Factory>
Fmi2Api in_process_api() {
  Fmi2Api a;
  a.getTypesPlatform = &fmi2GetTypesPlatform;
  a.getVersion = &fmi2GetVersion;
  a.setDebugLogging = &fmi2SetDebugLogging;
  a.instantiate = &detail::instantiate_in_process<Factory>;
  a.freeInstance = &fmi2FreeInstance;
  a.setupExperiment = &fmi2SetupExperiment;
  a.enterInitializationMode = &fmi2EnterInitializationMode;
  a.exitInitializationMode = &fmi2ExitInitializationMode;
  a.terminate = &fmi2Terminate;
  a.reset = &fmi2Reset;
  a.getReal = &fmi2GetReal;
  a.getInteger = &fmi2GetInteger;
  a.getBoolean = &fmi2GetBoolean;
  a.getString = &fmi2GetString;
  a.setReal = &fmi2SetReal;
  a.setInteger = &fmi2SetInteger;
  a.setBoolean = &fmi2SetBoolean;
  a.setString = &fmi2SetString;
  a.getFMUstate = &fmi2GetFMUstate;
  a.setFMUstate = &fmi2SetFMUstate;
  a.freeFMUstate = &fmi2FreeFMUstate;
  a.serializedFMUstateSize = &fmi2SerializedFMUstateSize;
  a.serializeFMUstate = &fmi2SerializeFMUstate;
  a.deSerializeFMUstate = &fmi2DeSerializeFMUstate;
  a.getDirectionalDerivative = &fmi2GetDirectionalDerivative;
  a.setRealInputDerivatives = &fmi2SetRealInputDerivatives;
  a.getRealOutputDerivatives = &fmi2GetRealOutputDerivatives;
  a.doStep = &fmi2DoStep;
  a.cancelStep = &fmi2CancelStep;
  a.getStatus = &fmi2GetStatus;
  a.getRealStatus = &fmi2GetRealStatus;
  a.getIntegerStatus = &fmi2GetIntegerStatus;
  a.getBooleanStatus = &fmi2GetBooleanStatus;
  a.getStringStatus = &fmi2GetStringStatus;
  return a;
}

}  // namespace dieselmpc::master
