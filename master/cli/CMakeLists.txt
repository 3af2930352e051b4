# The `dieselmpc` command line. Subcommands are listed in subcommands.cpp; a pipeline step adds its
# line there and links its library from its own folder: target_link_libraries(dieselmpc PRIVATE ...).
# --fmu-dir resolution of a system file's FMU sources (simulate, paper).
add_library(dmpc_fmu_dir STATIC fmu_dir.cpp)
target_include_directories(dmpc_fmu_dir PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(dmpc_fmu_dir PUBLIC dmpc_system)

add_library(dmpc_cli STATIC subcommands.cpp simulate.cpp check.cpp check_fmu.cpp elf_reader.cpp)
target_include_directories(dmpc_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(dmpc_cli PUBLIC dmpc_master dmpc_fmu_dir)

# The official FMI 2.0 and SSP 1.0 schemas are not part of the repository. When the shared folder has them
# they are copied into the build (<build>/schemas/), where `dieselmpc check` finds the FMI one relative to
# its own binary; no path is compiled in (docs/master.md, "check").
foreach(_schema fmi2-schema ssp-schema)
  if(EXISTS "${DIESELMPC_SHARED_DIR}/${_schema}")
    file(COPY "${DIESELMPC_SHARED_DIR}/${_schema}" DESTINATION "${CMAKE_BINARY_DIR}/schemas")
  else()
    message(STATUS "master/cli: no ${DIESELMPC_SHARED_DIR}/${_schema}: `dieselmpc check` validates against a schema "
                   "only with --schema-dir or DIESELMPC_FMI2_SCHEMA_DIR")
  endif()
endforeach()

add_executable(dieselmpc main.cpp)
target_link_libraries(dieselmpc PRIVATE dmpc_cli)
target_compile_definitions(dieselmpc PRIVATE DIESELMPC_VERSION="${PROJECT_VERSION}")
