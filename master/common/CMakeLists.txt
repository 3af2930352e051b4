# Small shared utilities of the master, usable by every pipeline step.
add_library(dmpc_csv STATIC csv_table.cpp)
target_include_directories(dmpc_csv PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_compile_features(dmpc_csv PUBLIC cxx_std_20)

# Header-only: usage_error.hpp (the one UsageError of the commands), cpu_time.hpp.
add_library(dmpc_common INTERFACE)
target_include_directories(dmpc_common INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_compile_features(dmpc_common INTERFACE cxx_std_20)
add_library(dieselmpc::common ALIAS dmpc_common)
