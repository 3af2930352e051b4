# Tests of the HierarchicalMPC library: QP solver, LPV tables, EMPC, airpath MPC, controller.
add_executable(hierarchicalmpc_tests
  alloc_counter.cpp
  qp_reference.cpp
  test_qp_solver.cpp
  synthetic_lpv.cpp
  test_lpv.cpp
  test_empc.cpp
  test_airpath_mpc.cpp
  test_controller.cpp
)
target_link_libraries(hierarchicalmpc_tests PRIVATE dieselmpc_hierarchicalmpc PkgConfig::NLOPT GTest::gtest_main Threads::Threads)
gtest_discover_tests(hierarchicalmpc_tests TEST_PREFIX "hierarchicalmpc." DISCOVERY_TIMEOUT 60)
