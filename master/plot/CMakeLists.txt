# Plotting library: time-series and scatter figures (stacked or side-by-side panels, legends, nice ticks,
# reference lines) drawn by cairo (Debian libcairo2-dev) to PNG, SVG and PDF. docs/study.md.
add_library(dmpc_plot STATIC ticks.cpp figure.cpp text.cpp draw.cpp polyline.cpp)
target_include_directories(dmpc_plot PUBLIC ${CMAKE_SOURCE_DIR}/master)
target_link_libraries(dmpc_plot PRIVATE PkgConfig::CAIRO)
target_compile_features(dmpc_plot PUBLIC cxx_std_20)
