# KPIs of a run: cumulative/peak NOx, average/peak soot, soot-limit violation time, % change against a
# baseline, airpath tracking error (RMS, steady state). docs/cycles.md.
add_library(dmpc_kpi STATIC src/kpi.cpp src/named.cpp)
add_library(dieselmpc::kpi ALIAS dmpc_kpi)
target_include_directories(dmpc_kpi PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dmpc_kpi PUBLIC dmpc_csv PRIVATE dmpc_text)
target_compile_features(dmpc_kpi PUBLIC cxx_std_20)
