# The identification (docs/identify.md): least squares on synthetic LPV systems, excitation, and reduced
# end-to-end runs through the project's FMUs.
if(TARGET dmpc_identify)
  add_executable(test_identify test_fit.cpp test_identify_fmu.cpp)
  target_link_libraries(test_identify PRIVATE dmpc_identify GTest::gtest_main)
  target_compile_definitions(test_identify PRIVATE
    IDENTIFY_TEST_FMU_DIR="${CMAKE_BINARY_DIR}/fmus"
    IDENTIFY_TEST_RESOURCES_DIR="${CMAKE_SOURCE_DIR}/resources")
  if(TARGET DieselAirpath_fmu AND TARGET EmissionsPhysics_fmu)
    add_dependencies(test_identify DieselAirpath_fmu EmissionsPhysics_fmu)
  endif()
  gtest_discover_tests(test_identify TEST_PREFIX "identify." DISCOVERY_TIMEOUT 60)
endif()
