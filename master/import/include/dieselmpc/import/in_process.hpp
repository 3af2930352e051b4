// The FMI 2.0 functions linked into this process, as a function table for Fmu::in_process: a binary that
// links fmu/common's adapter with one unit (the fmu_<Name>_unit and dieselmpc_fmu_adapter object libraries)
// runs that unit in-process, through the same adapter and state machine as its FMU, without dlopen:
//
//   auto fmu = Fmu::in_process(build/fmus/EmissionsPhysics, linked_fmi2_api(), "EmissionsPhysics (in-process)");
//
// A binary holds at most one unit this way (the adapter's fmi2* symbols are global). Only calling
// linked_fmi2_api() needs the adapter; including this header does not.
#pragma once

#include "fmi2/fmi2Functions.h"
#include "dieselmpc/import/binding.hpp"

namespace dieselmpc::master {

inline Fmi2Api linked_fmi2_api() {
  Fmi2Api a;
  a.getTypesPlatform = &fmi2GetTypesPlatform;
  a.getVersion = &fmi2GetVersion;
  a.setDebugLogging = &fmi2SetDebugLogging;
  a.instantiate = &fmi2Instantiate;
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
