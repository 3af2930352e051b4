# Plot library: PNG encoder/reader round trip, checksums, nice ticks, line pixels, gaps, errors.
add_executable(test_plot test_plot.cpp)
target_link_libraries(test_plot PRIVATE dmpc_plot GTest::gtest_main)
gtest_discover_tests(test_plot TEST_PREFIX "plot.")
