# The include-layering check against docs/CONTRIBUTING.md's layer table, with its self-test on small trees.
add_executable(test_layering test_layering.cpp layering.cpp)
target_link_libraries(test_layering PRIVATE dieselmpc::test_paths GTest::gtest_main)
gtest_discover_tests(test_layering TEST_PREFIX "layering.")
