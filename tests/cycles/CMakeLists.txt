# Cycle tables, characteristic speeds, denormalization and scenarios (docs/cycles.md).
add_executable(test_cycles test_cycle_table.cpp test_characteristic_speeds.cpp test_denormalize.cpp test_scenario.cpp)
target_link_libraries(test_cycles PRIVATE dmpc_cycles dieselmpc::test_support dieselmpc::test_paths GTest::gtest_main)
gtest_discover_tests(test_cycles TEST_PREFIX "cycles.")

# The calibration adapter and the `cycle` command (through the command line's table).
add_executable(test_cycles_calibration test_from_calibration.cpp)
target_link_libraries(test_cycles_calibration PRIVATE dmpc_cycles dmpc_cli dieselmpc::test_paths GTest::gtest_main)
gtest_discover_tests(test_cycles_calibration TEST_PREFIX "cycles.")
