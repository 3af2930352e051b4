# `dieselmpc retarget` (docs/retarget.md): its rules on the shipped files and a shortened end-to-end run on the
# built DieselAirpath.fmu, then the study on the folder it wrote.
add_executable(test_retarget test_retarget.cpp)
target_link_libraries(test_retarget PRIVATE dmpc_retarget dmpc_cli GTest::gtest_main dieselmpc::test_paths dieselmpc::test_support)
add_dependencies(test_retarget DieselAirpath_fmu EmissionsPhysics_fmu EmissionsNN_fmu HierarchicalMPC_fmu)
gtest_discover_tests(test_retarget TEST_PREFIX "retarget." DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900)
