# The master's tests: CSV table, import, SSP system, execution, CLI (runs the dieselmpc binary).
add_executable(test_master_csv test_csv_table.cpp)
target_link_libraries(test_master_csv PRIVATE dmpc_csv GTest::gtest_main)
gtest_discover_tests(test_master_csv TEST_PREFIX "master.")

add_library(dmpc_master_testkit STATIC fmu_builder.cpp)
target_link_libraries(dmpc_master_testkit PUBLIC PkgConfig::LIBZIP)
target_compile_definitions(dmpc_master_testkit PRIVATE
  DMPC_FIXTURE_FMU_DIR="${DMPC_FIXTURE_FMU_DIR}"
  DMPC_NOCANCEL_SO="$<TARGET_FILE:dmpc_fixture_gain_nocancel>"
  DMPC_SHARED_DIR="${DIESELMPC_SHARED_DIR}")
add_dependencies(dmpc_master_testkit dmpc_fixture_fmus)

add_executable(test_master test_import.cpp test_system.cpp test_execution.cpp)
target_link_libraries(test_master PRIVATE dmpc_master dmpc_master_testkit GTest::gtest_main)
gtest_discover_tests(test_master TEST_PREFIX "master.")

add_executable(test_master_cli test_cli.cpp)
target_link_libraries(test_master_cli PRIVATE dmpc_csv dmpc_master_testkit GTest::gtest_main)
target_compile_definitions(test_master_cli PRIVATE DMPC_CLI="$<TARGET_FILE:dieselmpc>")
add_dependencies(test_master_cli dieselmpc)
gtest_discover_tests(test_master_cli TEST_PREFIX "master.")
