# Study tables on hand-made KPI values: every cell, % changes, agreement, Markdown/CSV parse-back.
add_executable(test_study test_study.cpp)
target_link_libraries(test_study PRIVATE dmpc_study GTest::gtest_main)
gtest_discover_tests(test_study TEST_PREFIX "study.")
