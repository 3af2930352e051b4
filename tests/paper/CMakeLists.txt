# The paper study: a shortened study end to end (every output file, tables parsed back cell by cell,
# KPIs against a second implementation on the written time series) and bad inputs (unknown tuning,
# missing .ssv / FMU, a failing run next to a good one), the FMUs' resources against the source tree's. docs/study.md.
add_executable(test_paper paper_testkit.cpp test_plan.cpp test_study_e2e.cpp test_failures.cpp test_fmu_resources.cpp)
target_link_libraries(test_paper PRIVATE dmpc_paper dieselmpc::test_support dieselmpc::test_paths dieselmpc::test_in_process_units
                      GTest::gtest_main)
add_dependencies(test_paper dieselmpc DieselAirpath_fmu EmissionsNN_fmu EmissionsPhysics_fmu HierarchicalMPC_fmu dmpc_fixture_fmus)
gtest_discover_tests(test_paper TEST_PREFIX "paper." PROPERTIES TIMEOUT 300)
