# The `dieselmpc` command line: the command table (src/commands.cpp) on CLI11, one file per command binding
# its options to the step's typed options; every step is a library below this folder.
find_package(CLI11 CONFIG REQUIRED)

add_library(dmpc_cli STATIC src/cli.cpp src/command_line.cpp src/commands.cpp
  src/simulate_command.cpp src/check_command.cpp src/calibrate_command.cpp src/dyno_command.cpp src/identify_command.cpp
  src/train_command.cpp src/paper_command.cpp src/sweep_command.cpp src/cycle_command.cpp src/retarget_command.cpp)
add_library(dieselmpc::cli ALIAS dmpc_cli)
target_include_directories(dmpc_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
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

add_executable(dieselmpc src/main.cpp)
target_link_libraries(dieselmpc PRIVATE dieselmpc::cli)
target_include_directories(dmpc_cli PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_include_directories(dieselmpc PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
