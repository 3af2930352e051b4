# Cycle tables, characteristic speeds, denormalization and scenarios (docs/cycles.md).
add_executable(test_cycles test_cycle_table.cpp test_characteristic_speeds.cpp test_denormalize.cpp test_scenario.cpp)
target_link_libraries(test_cycles PRIVATE dmpc_cycles dieselmpc::test_support GTest::gtest_main)
target_compile_definitions(test_cycles PRIVATE
  DMPC_CYCLES_DIR="${CMAKE_SOURCE_DIR}/cycles"
  DMPC_SHARED_CYCLES_DIR="${DIESELMPC_SHARED_DIR}/cycles")
gtest_discover_tests(test_cycles TEST_PREFIX "cycles.")

# The calibration adapter and the `cycle` command (through the command line's table).
add_executable(test_cycles_calibration test_from_calibration.cpp)
target_link_libraries(test_cycles_calibration PRIVATE dmpc_cycles dmpc_cli GTest::gtest_main)
target_compile_definitions(test_cycles_calibration PRIVATE DMPC_CALIBRATION_DIR="${CMAKE_SOURCE_DIR}/resources/calibration")
gtest_discover_tests(test_cycles_calibration TEST_PREFIX "cycles.")
