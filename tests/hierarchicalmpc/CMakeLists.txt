# Tests of the HierarchicalMPC library: QP solver, LPV tables, EMPC, airpath MPC, controller.
add_executable(hierarchicalmpc_tests
  alloc_counter.cpp
  test_qp_solver.cpp
  test_lpv.cpp
  test_empc.cpp
  test_airpath_mpc.cpp
  test_controller.cpp
  test_airpath_tuning.cpp
)
target_link_libraries(hierarchicalmpc_tests PRIVATE dieselmpc_hierarchicalmpc dieselmpc::hierarchicalmpc_reference GTest::gtest_main
                      Threads::Threads)
gtest_discover_tests(hierarchicalmpc_tests TEST_PREFIX "hierarchicalmpc." DISCOVERY_TIMEOUT 60)

# The FMU through its C API (the master's importer) and in closed loop with the DieselAirpath FMU.
if(TARGET HierarchicalMPC_fmu AND TARGET DieselAirpath_fmu AND TARGET dmpc_master)
  add_executable(hierarchicalmpc_fmu_tests test_fmu.cpp)
  target_link_libraries(hierarchicalmpc_fmu_tests PRIVATE dieselmpc::test_paths dieselmpc_hierarchicalmpc dieselmpc::hierarchicalmpc_reference dmpc_master dieselmpc::calibration
                        dmpc_airpath_model GTest::gtest_main Threads::Threads)
  target_compile_definitions(hierarchicalmpc_fmu_tests PRIVATE
    HIERARCHICALMPC_FMU_DIR="${CMAKE_BINARY_DIR}/fmus/HierarchicalMPC"
    DIESEL_AIRPATH_FMU_FILE="${CMAKE_BINARY_DIR}/fmus/DieselAirpath.fmu"
    DIESELMPC_RESOURCES_DIR="${PROJECT_SOURCE_DIR}/resources"
    DIESELMPC_SHARED_DIR="${DIESELMPC_SHARED_DIR}")
  add_dependencies(hierarchicalmpc_fmu_tests HierarchicalMPC_fmu DieselAirpath_fmu)
  gtest_discover_tests(hierarchicalmpc_fmu_tests TEST_PREFIX "hierarchicalmpc." DISCOVERY_TIMEOUT 60)
endif()
