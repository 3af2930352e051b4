# DieselAirpath: the Wahlstrom-Eriksson MVEM plant as a plain C++ library (dmpc_airpath_model), and the
# FMU unit on top of it (through the FMI export layer of fmu/common).
add_library(dmpc_airpath_model STATIC
  src/parameters.cpp
  src/model.cpp
  src/steady_state.cpp
  src/simulator.cpp
  src/fuel_maps.cpp
  src/input_policy.cpp
  src/smoke_limiter.cpp
)
add_library(dieselmpc::dieselairpath ALIAS dmpc_airpath_model)
target_include_directories(dmpc_airpath_model PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dmpc_airpath_model PUBLIC Eigen3::Eigen PRIVATE dieselmpc_sundials dieselmpc::text)
set_target_properties(dmpc_airpath_model PROPERTIES POSITION_INDEPENDENT_CODE ON)

# The FMU (FMI 2.0 Co-Simulation): <build>/fmus/DieselAirpath.fmu, SUNDIALS linked statically.
dieselmpc_add_fmu(
  NAME DieselAirpath
  MODEL_IDENTIFIER DieselAirpath
  SOURCES unit/airpath_unit.cpp
  LINK_LIBRARIES dmpc_airpath_model dieselmpc_sundials dieselmpc::signals
  RESOURCES ${PROJECT_SOURCE_DIR}/resources/dieselairpath/engine_parameters.txt
            ${PROJECT_SOURCE_DIR}/resources/dieselairpath/fuel_system_maps.csv
            ${PROJECT_SOURCE_DIR}/resources/dieselairpath/smoke_limiter.csv)
