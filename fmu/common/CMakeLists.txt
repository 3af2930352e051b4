# The one adapter between the FMI 2.0 C API and a C++ unit (see docs/fmu-layer.md).
#  dieselmpc_fmu_core    : unit interface, declarations, GUID, state writer/reader, resource URI
#                          (also linked by the modelDescription generator and by tests)
#  dieselmpc_fmu_adapter : the fmi2* functions and the state machine; OBJECT library so that every FMU
#                          shared library gets all of them, referenced or not. fmi2Instantiate is apart,
#  dieselmpc_fmu_export  : in the FMU's library, for the one unit it holds (create_unit); a binary that links
#                          units in-process (master/import/include/dieselmpc/import/in_process.hpp) links
#                          the adapter without it and instantiates each unit by its own factory
add_library(dieselmpc_fmu_core STATIC
  src/variable.cpp
  src/logger.cpp
  src/state_io.cpp
  src/guid.cpp
  src/resource_uri.cpp)
target_include_directories(dieselmpc_fmu_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dieselmpc_fmu_core PUBLIC fmi2_api dieselmpc::text)
set_target_properties(dieselmpc_fmu_core PROPERTIES
  POSITION_INDEPENDENT_CODE ON CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)

add_library(dieselmpc_fmu_adapter OBJECT src/instance.cpp src/instance_state.cpp src/fmi2_exports.cpp)
target_link_libraries(dieselmpc_fmu_adapter PUBLIC dieselmpc_fmu_core)
set_target_properties(dieselmpc_fmu_adapter PROPERTIES
  POSITION_INDEPENDENT_CODE ON CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
add_library(dieselmpc_fmu_export OBJECT src/fmi2_instantiate.cpp)
target_link_libraries(dieselmpc_fmu_export PUBLIC dieselmpc_fmu_core)
set_target_properties(dieselmpc_fmu_export PROPERTIES
  POSITION_INDEPENDENT_CODE ON CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
