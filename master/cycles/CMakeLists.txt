# Cycle tables (WHTC, FTP), their denormalization per GTR 4 / 40 CFR 86+1065, the step/ramp case, the
# scenarios (exogenous input series) that drive a system, the shipped scenarios from the calibration's
# tables and the `cycle` command (command.hpp). docs/cycles.md.
add_library(dmpc_cycles STATIC src/cycle_table.cpp src/characteristic_speeds.cpp src/denormalize.cpp src/scenario.cpp
                               src/shipped_scenario.cpp src/command.cpp)
add_library(dieselmpc::cycles ALIAS dmpc_cycles)
target_include_directories(dmpc_cycles PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dmpc_cycles PUBLIC dieselmpc::csv dmpc_algorithm dieselmpc::calibration dieselmpc::common
                          PRIVATE dieselmpc::datadir)
target_compile_features(dmpc_cycles PUBLIC cxx_std_20)
target_link_libraries(dmpc_cycles PUBLIC dieselmpc::signals)  # the contract's signal names
target_include_directories(dmpc_cycles PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
