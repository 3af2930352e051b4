# `dieselmpc simulate`: a system or one FMU on the in-process master, results to CSV.
add_library(dmpc_simulate STATIC src/simulate.cpp)
add_library(dieselmpc::simulate ALIAS dmpc_simulate)
target_include_directories(dmpc_simulate PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dmpc_simulate PUBLIC dmpc_master dieselmpc::common PRIVATE dieselmpc::datadir)
target_include_directories(dmpc_simulate PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
