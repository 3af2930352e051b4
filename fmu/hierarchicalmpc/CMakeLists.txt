# HierarchicalMPC: the QP solver, the LPV evaluation library, the EMPC and airpath MPC formulations and the
# multi-rate controller object, as one plain C++ library (the FMU unit class links it later).
add_library(dieselmpc_hierarchicalmpc STATIC
  qp/qp_problem.cpp
  qp/qp_solver.cpp
  lpv/lpv_table.cpp
  lpv/lpv_file.cpp
  empc/empc.cpp
  airpath/airpath_mpc.cpp
  controller/hierarchical_controller.cpp
)
target_include_directories(dieselmpc_hierarchicalmpc PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(dieselmpc_hierarchicalmpc PUBLIC Eigen3::Eigen)
target_compile_features(dieselmpc_hierarchicalmpc PUBLIC cxx_std_20)
