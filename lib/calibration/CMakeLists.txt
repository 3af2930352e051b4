# The calibration tables (baseline_calibration.csv) read by the HierarchicalMPC FMU, cycles, dyno and
# identify, written by `dieselmpc calibrate` (docs/calibration.md). CSV only: no NLopt, no libxml2.
add_library(dmpc_calibration STATIC src/tables.cpp)
add_library(dieselmpc::calibration ALIAS dmpc_calibration)
target_include_directories(dmpc_calibration PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dmpc_calibration PUBLIC dmpc_csv)
target_compile_features(dmpc_calibration PUBLIC cxx_std_20)
set_target_properties(dmpc_calibration PROPERTIES POSITION_INDEPENDENT_CODE ON)  # usable inside an FMU .so
