# GoogleTest suite of the DieselAirpath plant; ctest names start with "airpath."
add_executable(dmpc_airpath_tests
  test_parameters.cpp
  test_model_checkpoints.cpp
  test_steady_state.cpp
  test_simulator.cpp
  test_jacobian.cpp
  test_fuel_maps.cpp
  test_input_policy.cpp
  test_smoke_limiter.cpp
  test_fmu.cpp  # the FMU through its C API
)
target_link_libraries(dmpc_airpath_tests PRIVATE dieselmpc::test_paths dmpc_airpath_model GTest::gtest_main)
target_link_libraries(dmpc_airpath_tests PRIVATE dieselmpc::test_support Threads::Threads)
add_dependencies(dmpc_airpath_tests DieselAirpath_fmu)
gtest_discover_tests(dmpc_airpath_tests TEST_PREFIX "airpath." DISCOVERY_TIMEOUT 60)
