# Tests of `dieselmpc dyno` (docs/dyno.md): design, end-to-end runs through the master on the built FMUs,
# determinism, sensor delays, settling, file layout, failures. ctest prefix "dyno.".
add_executable(test_dyno test_sensor.cpp test_design.cpp test_cell_runs.cpp test_dataset_cli.cpp test_shipped.cpp)
target_link_libraries(test_dyno PRIVATE dieselmpc::test_paths dmpc_dyno dmpc_airpath_model dmpc_emissions_physics dieselmpc::csv GTest::gtest_main)
add_dependencies(test_dyno DieselAirpath_fmu EmissionsPhysics_fmu EmissionsNN_fmu HierarchicalMPC_fmu dieselmpc)
target_sources(test_dyno PRIVATE test_calibration_envelope.cpp)
target_link_libraries(test_dyno PRIVATE dieselmpc::calibration dieselmpc::test_support)
gtest_discover_tests(test_dyno TEST_PREFIX "dyno." DISCOVERY_TIMEOUT 60)
