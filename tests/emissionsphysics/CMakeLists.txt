# EmissionsPhysics tests. The formula suite needs only the library (the test-cell analysers are tested in
# tests/dyno/test_sensor.cpp); the checkpoint and tip-in suites take their operating points from the plant library (steady-state solver, CVODE simulator).
add_executable(dmpc_emissions_physics_tests
  test_formulas.cpp
)
target_link_libraries(dmpc_emissions_physics_tests PRIVATE dmpc_emissions_physics GTest::gtest_main)
gtest_discover_tests(dmpc_emissions_physics_tests DISCOVERY_TIMEOUT 60)

add_executable(dmpc_emissions_physics_plant_tests
  test_checkpoints.cpp
  test_tipin.cpp
)
target_link_libraries(dmpc_emissions_physics_plant_tests PRIVATE dieselmpc::test_paths
  dmpc_emissions_physics dmpc_airpath_model GTest::gtest_main)
gtest_discover_tests(dmpc_emissions_physics_plant_tests DISCOVERY_TIMEOUT 60)

# The FMU through its C API (the plant library for operating points), alone and coupled to the plant FMU.
add_executable(dmpc_emissions_physics_fmu_tests test_fmu.cpp test_coupled_fmus.cpp)
target_link_libraries(dmpc_emissions_physics_fmu_tests PRIVATE dieselmpc::test_paths
  dmpc_emissions_physics dmpc_airpath_model dieselmpc::test_support GTest::gtest_main
  Threads::Threads ${CMAKE_DL_LIBS})
add_dependencies(dmpc_emissions_physics_fmu_tests EmissionsPhysics_fmu DieselAirpath_fmu)
gtest_discover_tests(dmpc_emissions_physics_fmu_tests DISCOVERY_TIMEOUT 60)
