# EmissionsPhysics tests. The formula and sensor suites need only the library; the checkpoint and tip-in
# suites take their operating points from the plant library (steady-state solver, CVODE simulator).
add_executable(dmpc_emissions_physics_tests
  test_formulas.cpp
  test_sensor.cpp
)
target_link_libraries(dmpc_emissions_physics_tests PRIVATE dmpc_emissions_physics GTest::gtest_main)
gtest_discover_tests(dmpc_emissions_physics_tests DISCOVERY_TIMEOUT 60)

if(TARGET dmpc_airpath_model)
  add_executable(dmpc_emissions_physics_plant_tests
    test_checkpoints.cpp
    test_tipin.cpp
  )
  target_link_libraries(dmpc_emissions_physics_plant_tests PRIVATE
    dmpc_emissions_physics dmpc_airpath_model GTest::gtest_main)
  gtest_discover_tests(dmpc_emissions_physics_plant_tests DISCOVERY_TIMEOUT 60)
else()
  message(WARNING "tests/emissionsphysics: dmpc_airpath_model not found, plant checkpoint tests not built")
endif()
