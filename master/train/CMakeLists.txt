# The paper's NN training procedure (Sec. 2.1) and the `train` command (command.hpp).
#
# The float32 GEMMs (gemm.hpp) are the only ISA-specific code: src/gemm_avx2_fma.cpp (-mavx2 -mfma) and
# src/gemm_avx512.cpp (AVX-512 F/VL/DQ/BW) are chosen at run time by a CPU check, everything else is built for
# baseline x86-64, so the CLI and the tests linking dmpc_train run on any x86-64 (bench/emissionsnn: speeds).
add_library(dmpc_train STATIC
  src/rng.cpp
  src/mlp_trainer.cpp
  src/gemm.cpp
  src/gemm_avx2_fma.cpp
  src/gemm_avx512.cpp
  src/data_prep.cpp
  src/train_report.cpp
  src/coverage.cpp
  src/analyser_lag.cpp
  src/input_memory.cpp
  src/static_floor.cpp
  src/train_pipeline.cpp
  src/command.cpp)
add_library(dieselmpc::train ALIAS dmpc_train)
target_include_directories(dmpc_train PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dmpc_train PUBLIC dmpc_nn dieselmpc::csv dieselmpc::common Eigen3::Eigen PRIVATE dmpc_plot)
target_compile_features(dmpc_train PUBLIC cxx_std_20)
target_link_libraries(dmpc_train PUBLIC dieselmpc::signals)  # the contract's signal names
# GCC 12 reports false -Wmaybe-uninitialized positives inside its own AVX intrinsics headers when Eigen is
# built for AVX; they are not in our code.
set_source_files_properties(src/gemm_avx2_fma.cpp PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma;-Wno-maybe-uninitialized")
set_source_files_properties(src/gemm_avx512.cpp PROPERTIES COMPILE_OPTIONS
  "-mavx512f;-mavx512vl;-mavx512dq;-mavx512bw;-mfma;-Wno-maybe-uninitialized")
target_include_directories(dmpc_train PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
