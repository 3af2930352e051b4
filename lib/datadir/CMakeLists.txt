# dieselmpc::datadir: where the command finds resources/, cycles/ and fmus/ at run time (no build path
# compiled in). The build tree's <build>/share/dieselmpc is made by the top-level CMakeLists.txt.
add_library(dmpc_datadir STATIC src/datadir.cpp)
add_library(dieselmpc::datadir ALIAS dmpc_datadir)
target_include_directories(dmpc_datadir PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(dmpc_datadir PUBLIC cxx_std_20)
