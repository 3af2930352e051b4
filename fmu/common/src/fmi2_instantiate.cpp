// The FMU's exported fmi2Instantiate: the adapter's for the one unit of this library (create_unit).
// Apart from the rest of the adapter so that a binary linking several units in-process has no create_unit.
#include "dieselmpc/fmu/adapter.hpp"
#include "fmi2/fmi2Functions.h"

extern "C" fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                         fmi2String fmuResourceLocation, const fmi2CallbackFunctions* functions,
                                         fmi2Boolean visible, fmi2Boolean loggingOn) {
  return dieselmpc::fmu::instantiate(&dieselmpc::fmu::create_unit, instanceName, fmuType, fmuGUID,
                                     fmuResourceLocation, functions, visible, loggingOn);
}
