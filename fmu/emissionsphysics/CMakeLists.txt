# EmissionsPhysics: the virtual test cell's engine-out NOx/soot model (emissions-physics.md §B)
# and the test-cell analyser model, as a plain C++ library. No dependency on the plant: the unit
# receives the plant's signals through its inputs.
add_library(dmpc_emissions_physics
  src/errors.cpp
  src/model.cpp
  src/sensor.cpp
)
target_include_directories(dmpc_emissions_physics PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(dmpc_emissions_physics PUBLIC cxx_std_20)
