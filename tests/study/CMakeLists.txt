# Study tables on hand-made KPI values (every cell, % changes, agreement, Markdown/CSV parse-back) and
# the figure descriptions from hand-made results tables; issue 12 item 5's targets on hand-made KPIs.
add_executable(test_study test_study.cpp test_figures.cpp test_targets.cpp)
target_link_libraries(test_study PRIVATE dmpc_paper GTest::gtest_main)
gtest_discover_tests(test_study TEST_PREFIX "study.")
