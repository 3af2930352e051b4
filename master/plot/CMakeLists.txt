# Plotting library: time-series and scatter figures (stacked or side-by-side panels, legends, nice ticks,
# reference lines) drawn by cairo (Debian libcairo2-dev) to PNG, SVG and PDF. docs/study.md.
add_library(dmpc_plot STATIC src/ticks.cpp src/figure.cpp src/text.cpp src/draw.cpp src/polyline.cpp)
target_include_directories(dmpc_plot PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dmpc_plot PRIVATE PkgConfig::CAIRO)
target_compile_features(dmpc_plot PUBLIC cxx_std_20)
target_include_directories(dmpc_plot PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
