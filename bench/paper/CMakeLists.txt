# The whole study's timing (docs/study.md, "Benchmark"): `cmake --build <dir> --target bench_paper` runs
# `dieselmpc paper` on the shipped defaults (all 15 runs, 2 at a time) and prints per run the wall time,
# the real-time factor and where the time went: each FMU's doStep (plant, NN, physics, controller, of
# which the QPs by the controller's own solve-time outputs) and the master (data exchange, CSV recording).
add_executable(bench_paper_split time_split.cpp)
target_link_libraries(bench_paper_split PRIVATE dieselmpc::csv)
add_custom_target(bench_paper
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/time_paper.sh $<TARGET_FILE:dieselmpc> $<TARGET_FILE:bench_paper_split>
          ${CMAKE_BINARY_DIR}/fmus ${CMAKE_CURRENT_BINARY_DIR}/paper_out
  USES_TERMINAL)
add_dependencies(bench_paper dieselmpc bench_paper_split DieselAirpath_fmu EmissionsNN_fmu EmissionsPhysics_fmu
                 HierarchicalMPC_fmu)
# The reference measurement of one closed loop (docs/study.md, "CPU time of one WHTC run"): `cmake --build
# <dir> --target bench_whtc_loop` runs one WHTC closed loop (baseline tuning) pinned to one core and prints
# the load average, the process CPU time and the per-component wall and thread-CPU split.
add_custom_target(bench_whtc_loop
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/time_whtc_loop.sh $<TARGET_FILE:dieselmpc> $<TARGET_FILE:bench_paper_split>
          ${CMAKE_BINARY_DIR}/fmus ${CMAKE_CURRENT_BINARY_DIR}/whtc_loop_out
  USES_TERMINAL)
add_dependencies(bench_whtc_loop dieselmpc bench_paper_split DieselAirpath_fmu EmissionsNN_fmu EmissionsPhysics_fmu
                 HierarchicalMPC_fmu)
