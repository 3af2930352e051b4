# KPIs on hand-made series (docs/cycles.md, "KPIs").
add_executable(test_kpi test_kpi.cpp)
target_link_libraries(test_kpi PRIVATE dieselmpc::kpi GTest::gtest_main)
gtest_discover_tests(test_kpi TEST_PREFIX "kpi.")
