# Benchmarks of the DieselAirpath plant (Google Benchmark): open-loop WHTC, steady-state solve, model evaluation.
add_executable(dmpc_airpath_bench bench_airpath.cpp)
target_link_libraries(dmpc_airpath_bench PRIVATE dieselmpc::test_paths dmpc_airpath_model benchmark::benchmark)
