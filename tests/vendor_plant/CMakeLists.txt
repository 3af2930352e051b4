# The second plant (issue 14 item 5): VendorEngine.fmu, a 7.2 L six-cylinder engine written in plain C against
# the FMI 2.0 API the way an engine supplier writes one (src/vendor_engine.c, hand-written modelDescription.xml;
# nothing from fmu/common or DieselAirpath), packed here like tests/fixtures packs its fixtures.
# Output: ${CMAKE_BINARY_DIR}/tests/vendor_plant/VendorEngine.fmu (DMPC_VENDOR_FMU), target dmpc_vendor_engine_fmu.
# Tests: label "vendor_plant" (ctest -L vendor_plant runs them alone). Model and figures: docs/vendor_plant.md.
set(DMPC_VENDOR_FMU ${CMAKE_CURRENT_BINARY_DIR}/VendorEngine.fmu CACHE INTERNAL "The vendor-style second plant FMU")

add_library(dmpc_vendor_engine SHARED src/vendor_engine.c)
target_link_libraries(dmpc_vendor_engine PRIVATE fmi2_api m)
set_target_properties(dmpc_vendor_engine PROPERTIES PREFIX "" OUTPUT_NAME VendorEngine C_VISIBILITY_PRESET hidden
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/lib)
target_link_options(dmpc_vendor_engine PRIVATE -Wl,--no-undefined)
set(_stage ${CMAKE_CURRENT_BINARY_DIR}/stage)
add_custom_command(OUTPUT ${DMPC_VENDOR_FMU}
  COMMAND ${CMAKE_COMMAND} -E rm -rf ${_stage}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${_stage}/binaries/linux64
  COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/modelDescription.xml ${_stage}/
  COMMAND ${CMAKE_COMMAND} -E copy $<TARGET_FILE:dmpc_vendor_engine> ${_stage}/binaries/linux64/VendorEngine.so
  COMMAND ${CMAKE_COMMAND} -E rm -f ${DMPC_VENDOR_FMU}
  COMMAND ${CMAKE_COMMAND} -E chdir ${_stage} ${CMAKE_COMMAND} -E tar cf ${DMPC_VENDOR_FMU} --format=zip modelDescription.xml binaries
  DEPENDS dmpc_vendor_engine ${CMAKE_CURRENT_SOURCE_DIR}/modelDescription.xml
  COMMENT "Packaging the vendor plant VendorEngine.fmu"
  VERBATIM)
add_custom_target(dmpc_vendor_engine_fmu ALL DEPENDS ${DMPC_VENDOR_FMU})

# Its modelDescription.xml against the official FMI 2.0 schema, as tests/fixtures' are.
set(_fmi_schema "${DIESELMPC_SHARED_DIR}/fmi2-schema/fmi2ModelDescription.xsd")
find_program(XMLLINT xmllint)
if(XMLLINT AND EXISTS "${_fmi_schema}")
  add_test(NAME vendor_plant.model_description_schema
           COMMAND ${XMLLINT} --noout --schema "${_fmi_schema}" "${CMAKE_CURRENT_SOURCE_DIR}/modelDescription.xml")
  set_tests_properties(vendor_plant.model_description_schema PROPERTIES LABELS vendor_plant)
endif()

# `dieselmpc check` as a user runs it (the same criteria as master.check.<FMU> for ours).
add_test(NAME vendor_plant.check COMMAND dieselmpc check --timeout 300 ${DMPC_VENDOR_FMU})
set_tests_properties(vendor_plant.check PROPERTIES REQUIRED_FILES ${DMPC_VENDOR_FMU} TIMEOUT 600 LABELS vendor_plant)
if(EXISTS "${DIESELMPC_SHARED_DIR}/fmi2-schema")
  set_tests_properties(vendor_plant.check PROPERTIES
                       PASS_REGULAR_EXPRESSION "passed \\(0 errors" FAIL_REGULAR_EXPRESSION "NOT validated|FAILED")
endif()

# The engine's own tests through the master's importer: steady states over the range, no NaN, bad input.
add_executable(vendor_plant_tests test_vendor_engine.cpp)
target_link_libraries(vendor_plant_tests PRIVATE dmpc_master GTest::gtest_main dieselmpc::test_paths)
add_dependencies(vendor_plant_tests dmpc_vendor_engine_fmu DieselAirpath_fmu)
gtest_discover_tests(vendor_plant_tests TEST_PREFIX "vendor_plant." DISCOVERY_TIMEOUT 60 PROPERTIES LABELS vendor_plant)

# End to end (issue 14 item 5): `dieselmpc retarget --coarse` (its own dyno and network) on this plant and a
# shortened study, checked for tracking, no idle limit cycle and EMPC-B's NOx.
# One ctest with its own label: `ctest -L vendor_plant_e2e` (≈ 2 min on the loaded 2-core machine).
add_executable(vendor_plant_e2e_tests test_retarget_e2e.cpp)
target_link_libraries(vendor_plant_e2e_tests PRIVATE dieselmpc::csv dieselmpc::kpi dieselmpc::test_paths dieselmpc::test_support GTest::gtest_main)
add_dependencies(vendor_plant_e2e_tests dmpc_vendor_engine_fmu dieselmpc)
set(_acceptance "*NoActuatorLimitCycleAtIdle:*EmpcBLowersCycleNox")
add_test(NAME vendor_plant.retarget_e2e COMMAND vendor_plant_e2e_tests --gtest_filter=-${_acceptance})
set_tests_properties(vendor_plant.retarget_e2e PROPERTIES LABELS vendor_plant_e2e TIMEOUT 900)
# Issue 14's idle and cycle-NOx criteria on this plant (their own ctest, so a failure says which kind). DISABLED
# until session 6: the coarse grid then had no idle point (EGR chatter 11-12 % of the idle time under EMPC-B);
# retarget's coarse grid now holds the cycles' idle speed and a light-load fuel (docs/vendor_plant.md).
add_test(NAME vendor_plant.retarget_e2e_acceptance COMMAND vendor_plant_e2e_tests --gtest_filter=${_acceptance})
set_tests_properties(vendor_plant.retarget_e2e_acceptance PROPERTIES LABELS vendor_plant_e2e TIMEOUT 900
                     ENVIRONMENT DMPC_E2E_WORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/retarget_e2e_acceptance)
