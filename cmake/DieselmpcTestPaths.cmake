# dieselmpc::test_paths: the one generated header of the paths tests need,
# <build>/generated/test_paths/dieselmpc/test_paths.hpp (#include "dieselmpc/test_paths.hpp").
# Test and bench targets link it (target_link_libraries(... dieselmpc::test_paths)); product targets never.
configure_file("${CMAKE_CURRENT_LIST_DIR}/test_paths.hpp.in"
               "${PROJECT_BINARY_DIR}/generated/test_paths/dieselmpc/test_paths.hpp" @ONLY)
add_library(dmpc_test_paths INTERFACE)
add_library(dieselmpc::test_paths ALIAS dmpc_test_paths)
target_include_directories(dmpc_test_paths INTERFACE "${PROJECT_BINARY_DIR}/generated/test_paths")
