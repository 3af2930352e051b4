# dieselmpc::test_paths: the one generated header of the paths tests need,
# <build>/generated/test_paths/dieselmpc/test_paths.hpp (#include "dieselmpc/test_paths.hpp").
# Test and bench targets link it (target_link_libraries(... dieselmpc::test_paths)); product targets never.
# The executable's path is a generator expression, so the configured text is generated once more.
set(DMPC_TEST_CLI "$<TARGET_FILE:dieselmpc>")
configure_file("${CMAKE_CURRENT_LIST_DIR}/test_paths.hpp.in" "${PROJECT_BINARY_DIR}/generated/test_paths.hpp.in" @ONLY)
file(GENERATE OUTPUT "${PROJECT_BINARY_DIR}/generated/test_paths/dieselmpc/test_paths.hpp"
     INPUT "${PROJECT_BINARY_DIR}/generated/test_paths.hpp.in")
add_library(dmpc_test_paths INTERFACE)
add_library(dieselmpc::test_paths ALIAS dmpc_test_paths)
target_include_directories(dmpc_test_paths INTERFACE "${PROJECT_BINARY_DIR}/generated/test_paths")
