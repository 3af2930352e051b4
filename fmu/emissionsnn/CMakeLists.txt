# EmissionsNN: float32 inference of the paper's MLP (Sec. 2.1).
# No Eigen and no -march flags here: this library is linked into the FMU .so, which must run on any
# x86-64. The dense kernels are dispatched at run time (dense_kernels.hpp); the AVX2/FMA variant is
# compiled with a function attribute, so nothing else in the binary is built for AVX2.
add_library(dmpc_nn STATIC
  src/dense_kernels.cpp
  src/mlp_inference.cpp)
add_library(dieselmpc::emissionsnn ALIAS dmpc_nn)
target_include_directories(dmpc_nn PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dmpc_nn PUBLIC dieselmpc::nnweights dieselmpc::signals)  # the weights file format (lib/nnweights); contract.hpp's names
target_compile_features(dmpc_nn PUBLIC cxx_std_20)
# Linked into a shared object (the FMU).
set_target_properties(dmpc_nn PROPERTIES POSITION_INDEPENDENT_CODE ON)

# The EmissionsNN FMU: a thin unit over dmpc_nn (no Eigen, no trainer), packing the shipped weights
# (resources/emissionsnn/). A `weights` parameter naming another file replaces them at run time.
dieselmpc_add_fmu(
  NAME EmissionsNN
  MODEL_IDENTIFIER EmissionsNN
  SOURCES unit/emissions_nn_unit.cpp
  LINK_LIBRARIES dmpc_nn dieselmpc::signals
  RESOURCES ${PROJECT_SOURCE_DIR}/resources/emissionsnn/emissions_nn.weights)
target_include_directories(fmu_EmissionsNN_unit PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/unit)
