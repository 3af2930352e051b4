# Plotting library: time-series figures (stacked panels, legends, nice ticks, reference lines) to PNG
# (own encoder and rasteriser, Debian zlib for deflate) and SVG. docs/study.md.
find_package(ZLIB REQUIRED)
add_library(dmpc_plot STATIC font.cpp png.cpp ticks.cpp figure.cpp render.cpp svg.cpp polyline.cpp)
target_include_directories(dmpc_plot PUBLIC ${CMAKE_SOURCE_DIR}/master)
target_link_libraries(dmpc_plot PRIVATE ZLIB::ZLIB)
target_compile_features(dmpc_plot PUBLIC cxx_std_20)
