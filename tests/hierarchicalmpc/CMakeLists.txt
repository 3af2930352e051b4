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
add_executable(hierarchicalmpc_fmu_tests test_fmu.cpp)
target_link_libraries(hierarchicalmpc_fmu_tests PRIVATE dieselmpc::test_paths dieselmpc_hierarchicalmpc dieselmpc::hierarchicalmpc_reference dmpc_master dieselmpc::calibration
                      dmpc_airpath_model GTest::gtest_main Threads::Threads)
add_dependencies(hierarchicalmpc_fmu_tests HierarchicalMPC_fmu DieselAirpath_fmu)
gtest_discover_tests(hierarchicalmpc_fmu_tests TEST_PREFIX "hierarchicalmpc." DISCOVERY_TIMEOUT 60)
