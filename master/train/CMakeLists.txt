# The paper's NN training procedure (Sec. 2.1) and the `train` subcommand's entry function.
#
# DIESELMPC_NATIVE_TRAINER (default ON): compile the trainer with -march=native. Its float32 Eigen
# GEMMs then use AVX2/FMA (or AVX-512) kernels, ~3x faster than the SSE2 baseline. The flag is PUBLIC,
# so the executables and tests that link dmpc_train (the CLI, tests/emissionsnn) are built the same way
# and the Eigen float instantiations they share with the trainer are identical. It never reaches the
# FMU shared objects: those link dmpc_nn (no Eigen, run-time dispatched kernels), not dmpc_train.
# Turn it OFF to build a trainer/CLI binary that runs on any x86-64 (e.g. for packaging).
option(DIESELMPC_NATIVE_TRAINER "Build the NN trainer (and executables linking it) with -march=native" ON)

add_library(dmpc_train STATIC
  rng.cpp
  mlp_trainer.cpp
  data_prep.cpp
  train_report.cpp
  svg_plot.cpp
  train_pipeline.cpp
  train_main.cpp
  cli_entry.cpp)
target_include_directories(dmpc_train PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(dmpc_train PUBLIC dmpc_nn dmpc_csv Eigen3::Eigen)
target_compile_features(dmpc_train PUBLIC cxx_std_20)
if(DIESELMPC_NATIVE_TRAINER)
  # GCC 12 reports false -Wmaybe-uninitialized positives inside its own avx512fintrin.h when Eigen
  # is built for AVX-512; they are not in our code.
  target_compile_options(dmpc_train PUBLIC -march=native -Wno-maybe-uninitialized)
endif()

# `dieselmpc train` (the table line is in master/cli/subcommands.cpp).
if(COMMAND dieselmpc_add_cli_library)
  dieselmpc_add_cli_library(dmpc_train)
endif()
