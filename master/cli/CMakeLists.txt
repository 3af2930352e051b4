# The `dieselmpc` command line: the command table (commands.cpp) on CLI11, one file per command binding
# its options to the step's typed options; every step is a library below this folder.
find_package(CLI11 CONFIG REQUIRED)

add_library(dmpc_cli STATIC cli.cpp command_line.cpp commands.cpp
  simulate_command.cpp check_command.cpp calibrate_command.cpp dyno_command.cpp identify_command.cpp
  train_command.cpp paper_command.cpp sweep_command.cpp cycle_command.cpp retarget_command.cpp)
add_library(dieselmpc::cli ALIAS dmpc_cli)
target_include_directories(dmpc_cli PUBLIC ${CMAKE_SOURCE_DIR}/master)
target_link_libraries(dmpc_cli
  PUBLIC dieselmpc::common
  PRIVATE CLI11::CLI11 dieselmpc::simulate dieselmpc::check dieselmpc::calibrate dieselmpc::dyno dieselmpc::identify
          dieselmpc::train dieselmpc::paper dieselmpc::sweep dieselmpc::cycles dieselmpc::retarget)
target_compile_definitions(dmpc_cli PRIVATE DIESELMPC_VERSION="${PROJECT_VERSION}")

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
target_link_libraries(dieselmpc PRIVATE dieselmpc::cli)
