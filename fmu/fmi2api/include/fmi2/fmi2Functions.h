/* FMI 2.0 function prototypes (Co-Simulation subset plus common functions), declared from the
 * FMI 2.0.x standard, section 2.1. Exported unprefixed: FMI2_FUNCTION_PREFIX is not used.
 * FMI2_Export marks the symbols an FMU shared library makes visible; all else stays hidden. */
#ifndef DIESELMPC_FMI2_FUNCTIONS_H
#define DIESELMPC_FMI2_FUNCTIONS_H

#include "fmi2FunctionTypes.h"
#include "fmi2TypesPlatform.h"

#if defined(__GNUC__)
#define FMI2_Export __attribute__((visibility("default")))
#else
#define FMI2_Export
#endif

#ifdef __cplusplus
extern "C" {
#endif

#define fmi2Version "2.0"

/* Common functions */
FMI2_Export fmi2GetTypesPlatformTYPE fmi2GetTypesPlatform;
FMI2_Export fmi2GetVersionTYPE fmi2GetVersion;
FMI2_Export fmi2SetDebugLoggingTYPE fmi2SetDebugLogging;
FMI2_Export fmi2InstantiateTYPE fmi2Instantiate;
FMI2_Export fmi2FreeInstanceTYPE fmi2FreeInstance;
FMI2_Export fmi2SetupExperimentTYPE fmi2SetupExperiment;
FMI2_Export fmi2EnterInitializationModeTYPE fmi2EnterInitializationMode;
FMI2_Export fmi2ExitInitializationModeTYPE fmi2ExitInitializationMode;
FMI2_Export fmi2TerminateTYPE fmi2Terminate;
FMI2_Export fmi2ResetTYPE fmi2Reset;
FMI2_Export fmi2GetRealTYPE fmi2GetReal;
FMI2_Export fmi2GetIntegerTYPE fmi2GetInteger;
FMI2_Export fmi2GetBooleanTYPE fmi2GetBoolean;
FMI2_Export fmi2GetStringTYPE fmi2GetString;
FMI2_Export fmi2SetRealTYPE fmi2SetReal;
FMI2_Export fmi2SetIntegerTYPE fmi2SetInteger;
FMI2_Export fmi2SetBooleanTYPE fmi2SetBoolean;
FMI2_Export fmi2SetStringTYPE fmi2SetString;
FMI2_Export fmi2GetFMUstateTYPE fmi2GetFMUstate;
FMI2_Export fmi2SetFMUstateTYPE fmi2SetFMUstate;
FMI2_Export fmi2FreeFMUstateTYPE fmi2FreeFMUstate;
FMI2_Export fmi2SerializedFMUstateSizeTYPE fmi2SerializedFMUstateSize;
FMI2_Export fmi2SerializeFMUstateTYPE fmi2SerializeFMUstate;
FMI2_Export fmi2DeSerializeFMUstateTYPE fmi2DeSerializeFMUstate;
FMI2_Export fmi2GetDirectionalDerivativeTYPE fmi2GetDirectionalDerivative;

/* Co-Simulation functions */
FMI2_Export fmi2SetRealInputDerivativesTYPE fmi2SetRealInputDerivatives;
FMI2_Export fmi2GetRealOutputDerivativesTYPE fmi2GetRealOutputDerivatives;
FMI2_Export fmi2DoStepTYPE fmi2DoStep;
FMI2_Export fmi2CancelStepTYPE fmi2CancelStep;
FMI2_Export fmi2GetStatusTYPE fmi2GetStatus;
FMI2_Export fmi2GetRealStatusTYPE fmi2GetRealStatus;
FMI2_Export fmi2GetIntegerStatusTYPE fmi2GetIntegerStatus;
FMI2_Export fmi2GetBooleanStatusTYPE fmi2GetBooleanStatus;
FMI2_Export fmi2GetStringStatusTYPE fmi2GetStringStatus;

/* The function names as strings, for importers that resolve them with dlsym. */
#define DIESELMPC_FMI2_CS_FUNCTION_NAMES \
  "fmi2GetTypesPlatform", \
  "fmi2GetVersion", \
  "fmi2SetDebugLogging", \
  "fmi2Instantiate", \
  "fmi2FreeInstance", \
  "fmi2SetupExperiment", \
  "fmi2EnterInitializationMode", \
  "fmi2ExitInitializationMode", \
  "fmi2Terminate", \
  "fmi2Reset", \
  "fmi2GetReal", \
  "fmi2GetInteger", \
  "fmi2GetBoolean", \
  "fmi2GetString", \
  "fmi2SetReal", \
  "fmi2SetInteger", \
  "fmi2SetBoolean", \
  "fmi2SetString", \
  "fmi2GetFMUstate", \
  "fmi2SetFMUstate", \
  "fmi2FreeFMUstate", \
  "fmi2SerializedFMUstateSize", \
  "fmi2SerializeFMUstate", \
  "fmi2DeSerializeFMUstate", \
  "fmi2GetDirectionalDerivative", \
  "fmi2SetRealInputDerivatives", \
  "fmi2GetRealOutputDerivatives", \
  "fmi2DoStep", \
  "fmi2CancelStep", \
  "fmi2GetStatus", \
  "fmi2GetRealStatus", \
  "fmi2GetIntegerStatus", \
  "fmi2GetBooleanStatus", \
  "fmi2GetStringStatus"

#ifdef __cplusplus
}
#endif

#endif
