# `dieselmpc check`: what a strict importer checks on an FMU (archive, schema, FMI 2.0 rules, the binary's
# exports read from its ELF file, a short run in a child process).
add_library(dmpc_check STATIC src/check_fmu.cpp src/elf_reader.cpp src/command.cpp)
add_library(dieselmpc::check ALIAS dmpc_check)
target_include_directories(dmpc_check PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dmpc_check PUBLIC dmpc_master dieselmpc::common)
target_include_directories(dmpc_check PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
