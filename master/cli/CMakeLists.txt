# The `dieselmpc` command line. Subcommands are listed in subcommands.cpp; a pipeline step adds its
# line there and links its library from its own folder: target_link_libraries(dieselmpc PRIVATE ...).
# --fmu-dir resolution of a system file's FMU sources (simulate, paper).
add_library(dmpc_fmu_dir STATIC fmu_dir.cpp)
target_include_directories(dmpc_fmu_dir PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(dmpc_fmu_dir PUBLIC dmpc_system)

add_library(dmpc_cli STATIC subcommands.cpp simulate.cpp check.cpp check_fmu.cpp elf_reader.cpp)
target_include_directories(dmpc_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(dmpc_cli PUBLIC dmpc_master dmpc_fmu_dir)
target_compile_definitions(dmpc_cli PRIVATE
  DIESELMPC_DEFAULT_FMI2_SCHEMA_DIR="${DIESELMPC_SHARED_DIR}/fmi2-schema")

add_executable(dieselmpc main.cpp)
target_link_libraries(dieselmpc PRIVATE dmpc_cli)
target_compile_definitions(dieselmpc PRIVATE DIESELMPC_VERSION="${PROJECT_VERSION}")
