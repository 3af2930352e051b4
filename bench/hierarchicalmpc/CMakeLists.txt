# Solve-time benchmarks of the HierarchicalMPC QPs (closed loop over the WHTC, horizon scaling).
add_executable(hierarchicalmpc_bench bench_hierarchicalmpc.cpp)
target_link_libraries(hierarchicalmpc_bench PRIVATE dieselmpc::test_paths dieselmpc_hierarchicalmpc dieselmpc::hierarchicalmpc_reference benchmark::benchmark)

# Per-step cost of the FMU (doStep through the C API) in closed loop with the DieselAirpath FMU.
add_executable(hierarchicalmpc_fmu_bench bench_fmu.cpp)
target_link_libraries(hierarchicalmpc_fmu_bench PRIVATE dieselmpc::test_paths dieselmpc_hierarchicalmpc dieselmpc::hierarchicalmpc_reference dmpc_master dieselmpc::calibration
                      dmpc_airpath_model benchmark::benchmark)
add_dependencies(hierarchicalmpc_fmu_bench HierarchicalMPC_fmu DieselAirpath_fmu)

# Diagnostic: the airpath LPV model's DC gains against the plant's steady-state gains (docs/hierarchicalmpc.md §9.8).
add_executable(hierarchicalmpc_gain_check airpath_gain_check.cpp)
target_link_libraries(hierarchicalmpc_gain_check PRIVATE dieselmpc::test_paths dieselmpc_hierarchicalmpc dieselmpc::calibration dmpc_airpath_model)
