# Calibration: the table library (hand-made tables) and the calibration itself on reduced grids against
# the plant, plus the shipped resources/calibration files.
add_executable(dmpc_calibrate_tests test_tables.cpp test_calibration.cpp test_calibration_fmi.cpp)
target_link_libraries(dmpc_calibrate_tests PRIVATE dmpc_calibrate dmpc_cli GTest::gtest_main)
target_link_libraries(dmpc_calibrate_tests PRIVATE dieselmpc::test_paths dieselmpc::test_support)
# test_calibration_fmi.cpp runs `calibrate --plant` on the built DieselAirpath.fmu.
add_dependencies(dmpc_calibrate_tests DieselAirpath_fmu)
# ... and on the vendor-style plant (tests/vendor_plant), whose own smoke limiter cuts steady points.
add_dependencies(dmpc_calibrate_tests dmpc_vendor_engine_fmu)
gtest_discover_tests(dmpc_calibrate_tests TEST_PREFIX "calibrate." DISCOVERY_TIMEOUT 60)
