# KPIs of a run: cumulative/peak NOx, average/peak soot, soot-limit violation time, % change against a
# baseline, airpath tracking error (RMS, steady state). docs/cycles.md.
add_library(dmpc_kpi STATIC kpi.cpp named.cpp)
target_include_directories(dmpc_kpi PUBLIC ${CMAKE_SOURCE_DIR}/master)
target_link_libraries(dmpc_kpi PUBLIC dmpc_csv)
target_compile_features(dmpc_kpi PUBLIC cxx_std_20)
