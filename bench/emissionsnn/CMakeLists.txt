# EmissionsNN benchmarks: single-sample inference (generic vs AVX2 kernel, the FMU's code path) and
# training seconds per epoch at the paper's dataset size. run_bench.sh adds PyTorch side by side.
add_executable(bench_emissionsnn bench_emissionsnn.cpp)
target_link_libraries(bench_emissionsnn PRIVATE dmpc_train benchmark::benchmark)

# The same training benchmark with only the baseline x86-64 GEMM (dmpc_train limited to it at run time,
# limit_gemm_isa), to measure what the run-time dispatched AVX2+FMA kernel buys.
add_executable(bench_emissionsnn_train_portable bench_emissionsnn.cpp)
target_compile_definitions(bench_emissionsnn_train_portable PRIVATE DIESELMPC_BENCH_TRAIN_ONLY=1
  DIESELMPC_BENCH_GENERIC_GEMM=1)
target_link_libraries(bench_emissionsnn_train_portable PRIVATE dmpc_train benchmark::benchmark)

add_executable(bench_emissionsnn_train_cli train_cli.cpp)
target_link_libraries(bench_emissionsnn_train_cli PRIVATE dmpc_cli)

# Inference through the EmissionsNN FMU's C API (set inputs, doStep, get outputs) vs the library call.
add_executable(bench_emissionsnn_fmu bench_fmu.cpp)
target_link_libraries(bench_emissionsnn_fmu PRIVATE dmpc_nn dmpc_import dieselmpc::test_paths benchmark::benchmark)
add_dependencies(bench_emissionsnn_fmu EmissionsNN_fmu)

# bfloat16 and int8 weight storage against the float32 reference on the shipped datasets, and the storages'
# effective weights as float32 files for closed-loop runs (docs/emissionsnn.md).
add_executable(bench_emissionsnn_storage_accuracy storage_accuracy.cpp)
target_link_libraries(bench_emissionsnn_storage_accuracy PRIVATE dmpc_nn dieselmpc::csv)
