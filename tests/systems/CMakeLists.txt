# The shipped system files (resources/systems/): schema-valid, and the closed loop runs through the master.
set(_ssd_schema "${DIESELMPC_SHARED_DIR}/ssp-schema/SystemStructureDescription.xsd")
find_program(XMLLINT xmllint)
if(XMLLINT AND EXISTS "${_ssd_schema}")
  add_test(NAME systems.closed_loop_ssd_schema
           COMMAND ${XMLLINT} --noout --schema "${_ssd_schema}" "${CMAKE_SOURCE_DIR}/resources/systems/closed_loop.ssd")
else()
  message(STATUS "tests/systems: no xmllint or no SSP schema at ${_ssd_schema}: schema test not registered")
endif()
add_test(NAME systems.closed_loop_step_ramp
         COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/closed_loop_step_ramp.sh"
                 "$<TARGET_FILE:dieselmpc>" "${CMAKE_BINARY_DIR}/fmus" "${CMAKE_SOURCE_DIR}"
                 "${CMAKE_CURRENT_BINARY_DIR}/closed_loop_run")
add_test(NAME systems.closed_loop_ssp
         COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/closed_loop_ssp.sh"
                 "$<TARGET_FILE:dieselmpc>" "${CMAKE_BINARY_DIR}/fmus" "${CMAKE_SOURCE_DIR}" "${CMAKE_BINARY_DIR}/closed_loop.ssp"
                 "${CMAKE_CURRENT_BINARY_DIR}/closed_loop_ssp" "${DIESELMPC_SHARED_DIR}/ssp-schema")
set_tests_properties(systems.closed_loop_ssp PROPERTIES REQUIRED_FILES "${CMAKE_BINARY_DIR}/closed_loop.ssp")

# Offset-free tracking of the shipped closed loop against the real plant FMU (actuator dynamics on).
add_executable(systems_closed_loop_tests test_closed_loop_tracking.cpp test_strict_importer.cpp closed_loop_harness.cpp)
target_link_libraries(systems_closed_loop_tests PRIVATE dmpc_master GTest::gtest_main)
target_link_libraries(systems_closed_loop_tests PRIVATE dieselmpc::test_paths dieselmpc::test_in_process_units)
add_dependencies(systems_closed_loop_tests HierarchicalMPC_fmu DieselAirpath_fmu EmissionsNN_fmu EmissionsPhysics_fmu)
# the strict importer also runs the loop with the second plant (tests/vendor_plant) swapped in
add_dependencies(systems_closed_loop_tests dmpc_vendor_engine_fmu)
gtest_discover_tests(systems_closed_loop_tests TEST_PREFIX "systems." DISCOVERY_TIMEOUT 60)
