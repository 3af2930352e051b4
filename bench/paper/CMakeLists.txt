# The whole study's timing (docs/study.md, "Benchmark"): `cmake --build <dir> --target bench_paper` runs
# `dieselmpc paper` on the shipped defaults (all 15 runs, 2 at a time) and prints per run the wall time,
# the real-time factor and where the time went: each FMU's doStep (plant, NN, physics, controller, of
# which the QPs by the controller's own solve-time outputs) and the master (data exchange, CSV recording).
if(NOT TARGET dmpc_paper)
  return()
endif()
add_executable(bench_paper_split time_split.cpp)
target_link_libraries(bench_paper_split PRIVATE dmpc_csv)
add_custom_target(bench_paper
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/time_paper.sh $<TARGET_FILE:dieselmpc> $<TARGET_FILE:bench_paper_split>
          ${CMAKE_BINARY_DIR}/fmus ${CMAKE_CURRENT_BINARY_DIR}/paper_out
  USES_TERMINAL)
add_dependencies(bench_paper dieselmpc bench_paper_split DieselAirpath_fmu EmissionsNN_fmu EmissionsPhysics_fmu
                 HierarchicalMPC_fmu)
