# Master overhead benchmarks (in-process, Google Benchmark) and the whole-command timing script.
# The fixture FMUs they run are built with the tests (tests/fixtures).
if(NOT DIESELMPC_BUILD_TESTS)
  message(STATUS "bench/master: fixture FMUs not built (DIESELMPC_BUILD_TESTS=OFF); master benchmarks skipped")
  return()
endif()
add_executable(bench_master bench_master.cpp)
target_link_libraries(bench_master PRIVATE dmpc_master dieselmpc::test_paths benchmark::benchmark)
add_dependencies(bench_master dmpc_fixture_fmus)

# Whole command: `cmake --build <dir> --target bench_master_cli` times dieselmpc simulate, 10^6 steps.
add_custom_target(bench_master_cli
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/time_simulate.sh $<TARGET_FILE:dieselmpc> ${DMPC_FIXTURE_FMU_DIR}
  DEPENDS dieselmpc dmpc_fixture_fmus
  USES_TERMINAL VERBATIM)

# Soak: a system run several times in one process (RSS after each run, bit-identical results).
add_executable(soak_closed_loop soak_closed_loop.cpp)
target_link_libraries(soak_closed_loop PRIVATE dmpc_master)
