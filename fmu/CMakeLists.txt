# The FMU side: the FMI 2.0 C API headers, the one C-API adapter, and one folder per unit.
add_library(fmi2_api INTERFACE)
target_include_directories(fmi2_api INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/fmi2api/include)

dieselmpc_add_child_dirs()
