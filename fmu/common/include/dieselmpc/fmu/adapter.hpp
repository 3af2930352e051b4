// The adapter's fmi2Instantiate for any unit: the FMU's exported fmi2Instantiate calls it with the FMU's one
// unit (create_unit, src/fmi2_instantiate.cpp); an importer that links units into its own process calls it
// with the unit it wants (master/import/include/dieselmpc/import/in_process.hpp). Every other fmi2* function of
// the adapter dispatches on the component it is handed, so it serves every unit of a process.
#pragma once

#include "dieselmpc/fmu/export_unit.hpp"
#include "fmi2/fmi2FunctionTypes.h"

namespace dieselmpc::fmu {

fmi2Component instantiate(UnitFactory factory, fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                          fmi2String fmuResourceLocation, const fmi2CallbackFunctions* functions,
                          fmi2Boolean visible, fmi2Boolean loggingOn);

}  // namespace dieselmpc::fmu
