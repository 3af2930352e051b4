# Cycle tables (WHTC, FTP), their denormalization per GTR 4 / 40 CFR 86+1065, the step/ramp case, and
# the scenarios (exogenous input series) that drive a system. docs/cycles.md.
add_library(dmpc_cycles STATIC cycle_table.cpp characteristic_speeds.cpp denormalize.cpp scenario.cpp)
target_include_directories(dmpc_cycles PUBLIC ${CMAKE_SOURCE_DIR}/master)
target_link_libraries(dmpc_cycles PUBLIC dieselmpc::csv dmpc_algorithm PRIVATE dieselmpc::datadir)
target_compile_features(dmpc_cycles PUBLIC cxx_std_20)

# With the calibration's table library: the `cycle` subcommand's entry (cli::cycle_main) and the adapter
# from_calibration.hpp. master/calibrate is added before this folder (name order).
if(TARGET dieselmpc::calibration)
  add_library(dmpc_cycles_cli STATIC cycle_main.cpp shipped_scenario.cpp)
  target_link_libraries(dmpc_cycles_cli PUBLIC dmpc_cycles dieselmpc::calibration PRIVATE dieselmpc::datadir)
  target_include_directories(dmpc_cycles_cli PRIVATE ${CMAKE_SOURCE_DIR}/master)  # cli/subcommands.hpp: UsageError only
  if(TARGET dieselmpc)
    target_link_libraries(dieselmpc PRIVATE dmpc_cycles_cli)
  endif()
endif()
