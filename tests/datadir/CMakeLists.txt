# lib/datadir: the run-time data folder ($DIESELMPC_DATA_DIR, share/dieselmpc above the executable), and
# no build path in the shipped binaries (the command and the product FMUs).
add_executable(test_datadir test_datadir.cpp)
target_link_libraries(test_datadir PRIVATE dieselmpc::datadir dieselmpc::test_paths GTest::gtest_main)
add_dependencies(test_datadir dieselmpc)
gtest_discover_tests(test_datadir TEST_PREFIX "datadir.")
