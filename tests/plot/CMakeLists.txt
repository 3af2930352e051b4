# Plot library: PNG/SVG/PDF files read back (cairo's PNG reader, libxml2, the PDF's own structure), nice ticks,
# where a line's pixels are, gaps, dashes, markers, the real font, errors.
add_executable(test_plot test_plot.cpp)
target_link_libraries(test_plot PRIVATE dmpc_plot PkgConfig::CAIRO PkgConfig::LIBXML2 GTest::gtest_main)
gtest_discover_tests(test_plot TEST_PREFIX "plot.")
