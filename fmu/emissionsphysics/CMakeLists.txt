# EmissionsPhysics: the virtual test cell's engine-out NOx/soot model (emissions-physics.md §B), as a
# plain C++ library (the test cell's analysers are master/dyno's sensor model). No dependency on the plant: the unit
# receives the plant's signals through its inputs.
add_library(dmpc_emissions_physics STATIC
  src/errors.cpp
  src/model.cpp
)
add_library(dieselmpc::emissionsphysics ALIAS dmpc_emissions_physics)
target_include_directories(dmpc_emissions_physics PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dmpc_emissions_physics PRIVATE dieselmpc::text)
target_compile_features(dmpc_emissions_physics PUBLIC cxx_std_20)

# The FMU: a thin unit on the library, through the one FMI 2.0 adapter (fmu/common).
set_target_properties(dmpc_emissions_physics PROPERTIES POSITION_INDEPENDENT_CODE ON)
dieselmpc_add_fmu(
  NAME EmissionsPhysics
  MODEL_IDENTIFIER EmissionsPhysics
  SOURCES unit/emissions_physics_unit.cpp
  LINK_LIBRARIES dmpc_emissions_physics dieselmpc::signals)
target_include_directories(fmu_EmissionsPhysics_unit PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/unit)
