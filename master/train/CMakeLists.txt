# The paper's NN training procedure (Sec. 2.1) and the `train` subcommand's entry function.
#
# The float32 GEMMs (gemm.hpp) are the only ISA-specific code: gemm_avx2_fma.cpp (-mavx2 -mfma) and
# gemm_avx512.cpp (AVX-512 F/VL/DQ/BW) are chosen at run time by a CPU check, everything else is built for
# baseline x86-64, so the CLI and the tests linking dmpc_train run on any x86-64 (bench/emissionsnn: speeds).
add_library(dmpc_train STATIC
  rng.cpp
  mlp_trainer.cpp
  gemm.cpp
  gemm_avx2_fma.cpp
  gemm_avx512.cpp
  data_prep.cpp
  train_report.cpp
  coverage.cpp
  train_pipeline.cpp
  train_main.cpp
  cli_entry.cpp)
target_include_directories(dmpc_train PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(dmpc_train PUBLIC dmpc_nn dieselmpc::csv Eigen3::Eigen PRIVATE dmpc_plot)
target_compile_features(dmpc_train PUBLIC cxx_std_20)
# GCC 12 reports false -Wmaybe-uninitialized positives inside its own AVX intrinsics headers when Eigen is
# built for AVX; they are not in our code.
set_source_files_properties(gemm_avx2_fma.cpp PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma;-Wno-maybe-uninitialized")
set_source_files_properties(gemm_avx512.cpp PROPERTIES COMPILE_OPTIONS
  "-mavx512f;-mavx512vl;-mavx512dq;-mavx512bw;-mfma;-Wno-maybe-uninitialized")

# `dieselmpc train` (the table line is in master/cli/subcommands.cpp).
if(COMMAND dieselmpc_add_cli_library)
  dieselmpc_add_cli_library(dmpc_train)
endif()
