# The tests' shared kit: one FMU loader for tests of the FMI C API (dlopen, every FMI 2.0 function, the FMU's
# log; include "dieselmpc/test_support/fmu_loader.hpp"). Tests of the master's use of FMUs go through
# master/import (and its in-process slaves, master/import/include/dieselmpc/import/in_process.hpp) instead.
# The shared setup: scratch folders and reading a file (scratch.hpp); the `dieselmpc` command run in the test
# process (command.hpp; the suite links dieselmpc::cli too), writing into a folder in a Scratch; a command line run
# by the shell in a child process (shell.hpp).
add_library(dmpc_test_support INTERFACE)
add_library(dieselmpc::test_support ALIAS dmpc_test_support)
target_include_directories(dmpc_test_support INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dmpc_test_support INTERFACE dieselmpc_md_xml fmi2_api Threads::Threads ${CMAKE_DL_LIBS})

# The four product units linked in-process (dieselmpc/test_support/in_process_units.hpp): the closed-loop suites
# run them through fmu/common's adapter without dlopen. The units' object files and the adapter without the
# FMU's fmi2Instantiate (each unit is instantiated by its own factory).
add_library(dmpc_test_in_process_units STATIC src/in_process_units.cpp)
add_library(dieselmpc::test_in_process_units ALIAS dmpc_test_in_process_units)
target_include_directories(dmpc_test_in_process_units PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dmpc_test_in_process_units PUBLIC dmpc_import PRIVATE dieselmpc::test_paths dieselmpc_fmu_adapter
  fmu_DieselAirpath_unit fmu_EmissionsNN_unit fmu_EmissionsPhysics_unit fmu_HierarchicalMPC_unit)
