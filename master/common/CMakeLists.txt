# Small shared utilities of the master, usable by every pipeline step.
add_library(dmpc_csv STATIC csv_table.cpp)
target_include_directories(dmpc_csv PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_compile_features(dmpc_csv PUBLIC cxx_std_20)
