# Tests of `dieselmpc dyno` (docs/dyno.md): design, end-to-end runs through the master on the built FMUs,
# determinism, sensor delays, settling, file layout, failures. ctest prefix "dyno.".
if(TARGET dmpc_dyno AND TARGET DieselAirpath_fmu AND TARGET EmissionsPhysics_fmu AND TARGET dmpc_airpath_model)
  add_executable(test_dyno test_sensor.cpp test_design.cpp test_cell_runs.cpp test_dataset_cli.cpp test_shipped.cpp)
  target_link_libraries(test_dyno PRIVATE dieselmpc::test_paths dmpc_dyno dmpc_airpath_model dmpc_emissions_physics dieselmpc::csv GTest::gtest_main)
  target_compile_definitions(test_dyno PRIVATE
    DYNO_TEST_SSD="${CMAKE_SOURCE_DIR}/resources/dyno/test_cell.ssd"
    DYNO_TEST_FMU_DIR="${CMAKE_BINARY_DIR}/fmus"
    DYNO_TEST_SHIPPED_DIR="${CMAKE_SOURCE_DIR}/resources/dyno"
    DYNO_TEST_CALIBRATION_DIR="${CMAKE_SOURCE_DIR}/resources/calibration")
  add_dependencies(test_dyno DieselAirpath_fmu EmissionsPhysics_fmu dieselmpc)
  if(TARGET dieselmpc::calibration)
    target_sources(test_dyno PRIVATE test_calibration_envelope.cpp)
    target_link_libraries(test_dyno PRIVATE dieselmpc::calibration)
  endif()
  gtest_discover_tests(test_dyno TEST_PREFIX "dyno." DISCOVERY_TIMEOUT 60)
else()
  message(WARNING "tests/dyno: dmpc_dyno, the plant/emissions FMUs or dmpc_airpath_model missing; dyno tests not built")
endif()
