# Calibration: the table library other steps read (dmpc_calibration: tables.hpp, CSV only) and the
# `calibrate` step itself (dmpc_calibrate: optimisations on the plant and emissions libraries, NLopt).
add_library(dmpc_calibration STATIC tables.cpp)
add_library(dieselmpc::calibration ALIAS dmpc_calibration)
target_include_directories(dmpc_calibration PUBLIC ${CMAKE_SOURCE_DIR}/master)
target_link_libraries(dmpc_calibration PUBLIC dmpc_csv)
target_compile_features(dmpc_calibration PUBLIC cxx_std_20)
set_target_properties(dmpc_calibration PROPERTIES POSITION_INDEPENDENT_CODE ON)  # usable inside an FMU .so

add_library(dmpc_calibrate STATIC engine_point.cpp calibration.cpp command.cpp)
add_library(dieselmpc::calibrate ALIAS dmpc_calibrate)
target_link_libraries(dmpc_calibrate PUBLIC dmpc_calibration dmpc_airpath_model dmpc_emissions_physics
                                      PkgConfig::NLOPT Threads::Threads dmpc_common)
target_compile_definitions(dmpc_calibrate PRIVATE
  DIESELMPC_VERSION="${PROJECT_VERSION}"
  DMPC_RESOURCES_DIR="${CMAKE_SOURCE_DIR}/resources")
