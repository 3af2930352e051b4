# Solve-time benchmarks of the HierarchicalMPC QPs (closed loop over the WHTC, horizon scaling).
add_executable(hierarchicalmpc_bench
  bench_hierarchicalmpc.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/../../tests/hierarchicalmpc/synthetic_lpv.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/../../tests/hierarchicalmpc/qp_reference.cpp
)
target_include_directories(hierarchicalmpc_bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../tests/hierarchicalmpc)
target_compile_definitions(hierarchicalmpc_bench PRIVATE DIESELMPC_SHARED_DIR="${DIESELMPC_SHARED_DIR}")
target_link_libraries(hierarchicalmpc_bench PRIVATE dieselmpc_hierarchicalmpc PkgConfig::NLOPT benchmark::benchmark)

# Per-step cost of the FMU (doStep through the C API) in closed loop with the DieselAirpath FMU.
if(TARGET HierarchicalMPC_fmu AND TARGET DieselAirpath_fmu AND TARGET dmpc_master)
  add_executable(hierarchicalmpc_fmu_bench
    bench_fmu.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/../../tests/hierarchicalmpc/plant_lpv.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/../../tests/hierarchicalmpc/synthetic_lpv.cpp)
  target_include_directories(hierarchicalmpc_fmu_bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../tests/hierarchicalmpc)
  target_compile_definitions(hierarchicalmpc_fmu_bench PRIVATE
    HIERARCHICALMPC_FMU_DIR="${CMAKE_BINARY_DIR}/fmus/HierarchicalMPC"
    DIESEL_AIRPATH_FMU_DIR="${CMAKE_BINARY_DIR}/fmus/DieselAirpath"
    DIESELMPC_RESOURCES_DIR="${PROJECT_SOURCE_DIR}/resources")
  target_link_libraries(hierarchicalmpc_fmu_bench PRIVATE dieselmpc_hierarchicalmpc dmpc_master dieselmpc::calibration
                        dmpc_airpath_model benchmark::benchmark)
  add_dependencies(hierarchicalmpc_fmu_bench HierarchicalMPC_fmu DieselAirpath_fmu)
endif()

# Diagnostic: the airpath LPV model's DC gains against the plant's steady-state gains (docs/hierarchicalmpc.md §9.8).
add_executable(hierarchicalmpc_gain_check airpath_gain_check.cpp)
target_compile_definitions(hierarchicalmpc_gain_check PRIVATE DIESELMPC_RESOURCES_DIR="${PROJECT_SOURCE_DIR}/resources")
target_link_libraries(hierarchicalmpc_gain_check PRIVATE dieselmpc_hierarchicalmpc dieselmpc::calibration dmpc_airpath_model)
