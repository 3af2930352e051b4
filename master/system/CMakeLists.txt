# The system: SSP 1.0 (.ssd/.ssv) subset, resolved against the FMUs, with the Gauss–Seidel order.
add_library(dmpc_system STATIC ssp.cpp system.cpp)
target_include_directories(dmpc_system PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(dmpc_system PUBLIC dmpc_import PRIVATE PkgConfig::LIBXML2)
