# The LPV model table (scheduled A, B, C, E matrices) and its text file, written by `dieselmpc identify`
# and read by the HierarchicalMPC FMU.
add_library(dmpc_lpv STATIC src/lpv_table.cpp src/lpv_file.cpp)
add_library(dieselmpc::lpv ALIAS dmpc_lpv)
target_include_directories(dmpc_lpv PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dmpc_lpv PUBLIC Eigen3::Eigen PRIVATE dmpc_text)
target_compile_features(dmpc_lpv PUBLIC cxx_std_20)
set_target_properties(dmpc_lpv PROPERTIES POSITION_INDEPENDENT_CODE ON)
