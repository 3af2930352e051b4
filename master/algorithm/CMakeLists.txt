# The stepping algorithm (Gauss–Seidel / Jacobi, fixed step, retry with FMU state) and exogenous inputs.
add_library(dmpc_algorithm STATIC src/exogenous.cpp src/stepping.cpp src/execution.cpp)
target_include_directories(dmpc_algorithm PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dmpc_algorithm PUBLIC dmpc_system dieselmpc::csv dieselmpc::common)
target_include_directories(dmpc_algorithm PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
