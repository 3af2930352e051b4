# The identification (docs/identify.md): least squares on synthetic LPV systems, excitation, and reduced
# end-to-end runs through the project's FMUs.
add_executable(test_identify test_fit.cpp test_identify_fmu.cpp test_dc_gain.cpp test_validation_readings.cpp)
# dmpc_airpath_model: the plant's steady-state solver, the second implementation of the DC gains.
target_link_libraries(test_identify PRIVATE dmpc_identify dmpc_airpath_model GTest::gtest_main)
target_link_libraries(test_identify PRIVATE dieselmpc::test_paths dieselmpc::test_support dieselmpc::test_in_process_units)
add_dependencies(test_identify DieselAirpath_fmu EmissionsPhysics_fmu EmissionsNN_fmu HierarchicalMPC_fmu)
gtest_discover_tests(test_identify TEST_PREFIX "identify." DISCOVERY_TIMEOUT 60)
