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
