# The FMU side: the FMI 2.0 C API headers, the one C-API adapter, and one folder per unit.
add_library(fmi2_api INTERFACE)
target_include_directories(fmi2_api INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/fmi2api/include)

add_subdirectory(common)            # the one FMI 2.0 adapter (layer 1): every unit below links it
add_subdirectory(dieselairpath)     # the plant
add_subdirectory(emissionsnn)       # the paper's NN
add_subdirectory(emissionsphysics)  # the test cell's emissions model
add_subdirectory(hierarchicalmpc)   # the controller
