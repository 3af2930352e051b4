/* FMI 2.0 types platform, declared from the FMI 2.0.x standard, section 2.1.
 * Written for dieselmpc from the specification text; the names and values are
 * fixed by the standard so that any FMI 2.0 importer can call our FMUs. */
#ifndef DIESELMPC_FMI2_TYPES_PLATFORM_H
#define DIESELMPC_FMI2_TYPES_PLATFORM_H

#define fmi2TypesPlatform "default"

typedef void* fmi2Component;            /* pointer to an FMU instance */
typedef void* fmi2ComponentEnvironment; /* pointer to the importer's environment */
typedef void* fmi2FMUstate;             /* pointer to a saved FMU state */
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char* fmi2String;
typedef char fmi2Byte;

#define fmi2True 1
#define fmi2False 0

#endif
