# EmissionsNN: the weights file format and float32 inference of the paper's MLP (Sec. 2.1).
# No Eigen and no -march flags here: this library is linked into the FMU .so, which must run on any
# x86-64. The dense kernels are dispatched at run time (dense_kernels.hpp); the AVX2/FMA variant is
# compiled with a function attribute, so nothing else in the binary is built for AVX2.
add_library(dmpc_nn STATIC
  crc32.cpp
  weights_file.cpp
  dense_kernels.cpp
  mlp_inference.cpp)
target_include_directories(dmpc_nn PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_compile_features(dmpc_nn PUBLIC cxx_std_20)
