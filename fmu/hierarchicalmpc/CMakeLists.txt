# HierarchicalMPC: the QP solver, the LPV evaluation library, the EMPC and airpath MPC formulations and the
# multi-rate controller object, as one plain C++ library (the FMU unit class links it later).
add_library(dieselmpc_hierarchicalmpc STATIC
  src/qp_problem.cpp
  src/qp_solver.cpp
  src/empc.cpp
  src/airpath_mpc.cpp
  src/airpath_parameters.cpp
  src/airpath_tuning.cpp
  src/hierarchical_controller.cpp
)
add_library(dieselmpc::hierarchicalmpc ALIAS dieselmpc_hierarchicalmpc)
target_include_directories(dieselmpc_hierarchicalmpc PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dieselmpc_hierarchicalmpc PUBLIC dieselmpc::lpv Eigen3::Eigen)
target_compile_features(dieselmpc_hierarchicalmpc PUBLIC cxx_std_20)

# The references the library is tested and benchmarked against (not linked into the FMU).
add_subdirectory(reference)

# The FMU: <build>/fmus/HierarchicalMPC.fmu. The look-up targets are read with dieselmpc::calibration (static, PIC,
# std only through dieselmpc::csv; no NLopt, no libxml2). Resources: the baseline calibration and the identified
# LPV table(s) resources/lpv/lpv*.txt written by `dieselmpc identify` (not its validation figures); the glob
# is re-checked at build time, so dropping a table in is enough.
file(GLOB hmpc_lpv_tables CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/resources/lpv/lpv*.txt)
dieselmpc_add_fmu(
  NAME HierarchicalMPC
  MODEL_IDENTIFIER HierarchicalMPC
  SOURCES unit/hierarchical_mpc_unit.cpp
  LINK_LIBRARIES dieselmpc_hierarchicalmpc dieselmpc::calibration dieselmpc::signals
  RESOURCES ${PROJECT_SOURCE_DIR}/resources/calibration/baseline_calibration.csv ${hmpc_lpv_tables})
