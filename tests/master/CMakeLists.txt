add_executable(test_master_csv test_csv_table.cpp)
target_link_libraries(test_master_csv PRIVATE dmpc_csv GTest::gtest_main)
gtest_discover_tests(test_master_csv TEST_PREFIX "master.")
