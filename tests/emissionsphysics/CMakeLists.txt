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
  target_link_libraries(dmpc_emissions_physics_plant_tests PRIVATE dieselmpc::test_paths
    dmpc_emissions_physics dmpc_airpath_model GTest::gtest_main)
  gtest_discover_tests(dmpc_emissions_physics_plant_tests DISCOVERY_TIMEOUT 60)
else()
  message(WARNING "tests/emissionsphysics: dmpc_airpath_model not found, plant checkpoint tests not built")
endif()

# The FMU through its C API (needs the FMI layer and the plant library for operating points).
if(TARGET EmissionsPhysics_fmu AND TARGET dmpc_airpath_model AND TARGET dieselmpc_md_xml)
  add_executable(dmpc_emissions_physics_fmu_tests test_fmu.cpp)
  if(TARGET DieselAirpath_fmu)
    target_sources(dmpc_emissions_physics_fmu_tests PRIVATE test_coupled_fmus.cpp)
    target_compile_definitions(dmpc_emissions_physics_fmu_tests PRIVATE
      DIESEL_AIRPATH_FMU_DIR="${CMAKE_BINARY_DIR}/fmus/DieselAirpath")
    add_dependencies(dmpc_emissions_physics_fmu_tests DieselAirpath_fmu)
  endif()
  target_link_libraries(dmpc_emissions_physics_fmu_tests PRIVATE dieselmpc::test_paths
    dmpc_emissions_physics dmpc_airpath_model dieselmpc::test_support GTest::gtest_main
    Threads::Threads ${CMAKE_DL_LIBS})
  target_compile_definitions(dmpc_emissions_physics_fmu_tests PRIVATE
    EMISSIONS_PHYSICS_FMU_DIR="${CMAKE_BINARY_DIR}/fmus/EmissionsPhysics")
  add_dependencies(dmpc_emissions_physics_fmu_tests EmissionsPhysics_fmu)
  gtest_discover_tests(dmpc_emissions_physics_fmu_tests DISCOVERY_TIMEOUT 60)
endif()
