# The names of the variables of the contract between the units (../shared/DESIGN.md), one header.
add_library(dmpc_signals INTERFACE)
add_library(dieselmpc::signals ALIAS dmpc_signals)
target_include_directories(dmpc_signals INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(dmpc_signals INTERFACE cxx_std_20)
