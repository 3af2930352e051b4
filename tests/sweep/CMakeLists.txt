# The sweep: spec parsing and expansion, the Latin hypercube's strata, run ids, result-file checks, the
# Pareto front against a brute-force second implementation, a small sweep end to end in threads
# (resume, damaged results, a failing run, another spec refused), and a real single-node SLURM cluster
# (threads vs job array bit for bit, a task killed mid-run and the resubmission). docs/sweep.md.
add_executable(test_sweep test_spec.cpp test_pareto.cpp test_results.cpp test_sweep_e2e.cpp)
target_link_libraries(test_sweep PRIVATE dmpc_sweep dieselmpc::cli dieselmpc::test_support dieselmpc::test_in_process_units
                      dieselmpc::test_paths GTest::gtest_main)
add_dependencies(test_sweep dieselmpc DieselAirpath_fmu EmissionsNN_fmu EmissionsPhysics_fmu HierarchicalMPC_fmu)
gtest_discover_tests(test_sweep TEST_PREFIX "sweep." PROPERTIES TIMEOUT 300)

# A real SLURM (Debian's slurmctld, slurmd, munge) started by scripts/slurm-local.sh in a folder of the
# test's own; fails, saying why, where slurmd cannot run.
add_test(NAME sweep.slurm_job_array
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/slurm_test.sh $<TARGET_FILE:dieselmpc> ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/fmus)
set_tests_properties(sweep.slurm_job_array PROPERTIES TIMEOUT 600 RUN_SERIAL TRUE)
add_test(NAME sweep.slurm_local_failure
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/slurm_local_failure_test.sh ${CMAKE_SOURCE_DIR})
set_tests_properties(sweep.slurm_local_failure PROPERTIES TIMEOUT 120 RUN_SERIAL TRUE)
