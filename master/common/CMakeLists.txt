# Small header-only utilities of the master, usable by every pipeline step: usage_error.hpp (the one
# UsageError of the commands), cpu_time.hpp, file_crc32.hpp (a file's CRC-32 with lib/nnweights' CRC).
add_library(dmpc_common INTERFACE)
add_library(dieselmpc::common ALIAS dmpc_common)
target_include_directories(dmpc_common INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(dmpc_common INTERFACE cxx_std_20)
target_link_libraries(dmpc_common INTERFACE dieselmpc::nnweights)
