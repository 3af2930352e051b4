# Solve-time benchmarks of the HierarchicalMPC QPs (closed loop over the WHTC, horizon scaling).
add_executable(hierarchicalmpc_bench
  bench_hierarchicalmpc.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/../../tests/hierarchicalmpc/synthetic_lpv.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/../../tests/hierarchicalmpc/qp_reference.cpp
)
target_include_directories(hierarchicalmpc_bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../tests/hierarchicalmpc)
target_compile_definitions(hierarchicalmpc_bench PRIVATE DIESELMPC_SHARED_DIR="${DIESELMPC_SHARED_DIR}")
target_link_libraries(hierarchicalmpc_bench PRIVATE dieselmpc_hierarchicalmpc PkgConfig::NLOPT benchmark::benchmark)
