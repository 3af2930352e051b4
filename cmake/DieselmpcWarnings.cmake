# dieselmpc::warnings: the project's compiler warnings as one INTERFACE target. The top-level
# CMakeLists.txt links it into every target it and its subfolders create (link_libraries), so no
# target is built without it. DIESELMPC_WERROR adds -Werror: CI turns it on (scripts/test.sh when
# CI=true); locally a new compiler's new warning does not stop a build.
option(DIESELMPC_WERROR "Treat compiler warnings as errors (on in CI)" OFF)
add_library(dmpc_warnings INTERFACE)
add_library(dieselmpc::warnings ALIAS dmpc_warnings)
target_compile_options(dmpc_warnings INTERFACE
  -Wall -Wextra -Wno-unused-parameter
  $<$<BOOL:${DIESELMPC_WERROR}>:-Werror>)
