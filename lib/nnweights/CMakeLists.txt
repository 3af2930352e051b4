# The EmissionsNN weights file (format, CRC-32, reading and writing), written by `dieselmpc train` and read
# by the EmissionsNN FMU. No Eigen and no -march flags: it is linked into the FMU .so.
add_library(dmpc_nnweights STATIC src/crc32.cpp src/weights_file.cpp)
add_library(dieselmpc::nnweights ALIAS dmpc_nnweights)
target_include_directories(dmpc_nnweights PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(dmpc_nnweights PUBLIC cxx_std_20)
set_target_properties(dmpc_nnweights PROPERTIES POSITION_INDEPENDENT_CODE ON)
