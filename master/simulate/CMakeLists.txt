# `dieselmpc simulate`: a system or one FMU on the in-process master, results to CSV.
add_library(dmpc_simulate STATIC simulate.cpp)
add_library(dieselmpc::simulate ALIAS dmpc_simulate)
target_include_directories(dmpc_simulate PUBLIC ${CMAKE_SOURCE_DIR}/master)
target_link_libraries(dmpc_simulate PUBLIC dmpc_master dieselmpc::common PRIVATE dieselmpc::datadir)
