# The master's tests: CSV table, import, SSP system, execution, CLI (runs the dieselmpc binary).
add_executable(test_master_csv test_csv_table.cpp)
target_link_libraries(test_master_csv PRIVATE dieselmpc::csv dieselmpc::test_support GTest::gtest_main)
gtest_discover_tests(test_master_csv TEST_PREFIX "master.")

add_library(dmpc_master_testkit STATIC fmu_builder.cpp)
target_link_libraries(dmpc_master_testkit PUBLIC PkgConfig::LIBZIP dieselmpc::test_support dieselmpc::test_paths)
add_dependencies(dmpc_master_testkit dmpc_fixture_fmus)

add_executable(test_master test_import.cpp test_system.cpp test_execution.cpp test_series_recorder.cpp test_isolation.cpp
  test_hostile_inputs.cpp)
target_link_libraries(test_master PRIVATE dmpc_master dmpc_cli dieselmpc::check dmpc_master_testkit GTest::gtest_main)
# test_import lists the resources of the build's HierarchicalMPC.fmu.
add_dependencies(test_master HierarchicalMPC_fmu)
gtest_discover_tests(test_master TEST_PREFIX "master.")

add_executable(test_master_cli test_cli.cpp)
target_link_libraries(test_master_cli PRIVATE dieselmpc::csv dmpc_master_testkit GTest::gtest_main)
target_link_libraries(test_master_cli PRIVATE dieselmpc::test_paths)
add_dependencies(test_master_cli dieselmpc)
gtest_discover_tests(test_master_cli TEST_PREFIX "master.")

# `dieselmpc check` must pass every FMU this project builds (registered by dieselmpc_add_fmu in
# fmu/* and in test folders configured before this one).
# As a user runs it: no schema option (the build's copy of the official schema is found beside the binary)
# and every output compared exactly when a run is replayed from a restored FMU state (no FMU of ours has
# outputs that measure the host). --timeout only for this shared machine's load.
get_property(_project_fmus GLOBAL PROPERTY DIESELMPC_FMUS)
foreach(entry IN LISTS _project_fmus)
  string(REPLACE "|" ";" fields "${entry}")
  list(GET fields 0 fmu_name)
  list(GET fields 2 fmu_archive)
  add_test(NAME master.check.${fmu_name}
           COMMAND dieselmpc check --timeout 300 ${fmu_archive})
  set_tests_properties(master.check.${fmu_name} PROPERTIES REQUIRED_FILES ${fmu_archive} TIMEOUT 600)
  if(EXISTS "${DIESELMPC_SHARED_DIR}/fmi2-schema")  # then the schema must have been used, not skipped
    set_tests_properties(master.check.${fmu_name} PROPERTIES
                         PASS_REGULAR_EXPRESSION "passed \\(0 errors" FAIL_REGULAR_EXPRESSION "NOT validated|FAILED")
  endif()
endforeach()

# The slave seam: the four units linked in-process through fmu/common's adapter (no dlopen) against their
# dlopen'ed FMUs.
add_executable(test_master_in_process test_in_process.cpp)
target_link_libraries(test_master_in_process PRIVATE dmpc_master dieselmpc::test_in_process_units
  dieselmpc::test_support GTest::gtest_main)
target_link_libraries(test_master_in_process PRIVATE dieselmpc::test_paths)
add_dependencies(test_master_in_process DieselAirpath_fmu EmissionsNN_fmu EmissionsPhysics_fmu HierarchicalMPC_fmu)
gtest_discover_tests(test_master_in_process TEST_PREFIX "master.")
