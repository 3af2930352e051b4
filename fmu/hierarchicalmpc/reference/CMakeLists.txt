# Second implementations and stand-in data the HierarchicalMPC library is verified and benchmarked against
# (tests/hierarchicalmpc, bench/hierarchicalmpc): a KKT checker, a brute-force active-set QP and NLopt's
# SLSQP (qp_reference), a synthetic LPV table with LPV plants (synthetic_lpv), and the DieselAirpath
# plant's steady-state linearisation as an LPV table (plant_lpv). Never linked into the FMU.
add_library(dmpc_hierarchicalmpc_reference STATIC
  src/synthetic_lpv.cpp
  src/qp_reference.cpp
  src/plant_lpv.cpp
)
add_library(dieselmpc::hierarchicalmpc_reference ALIAS dmpc_hierarchicalmpc_reference)
target_include_directories(dmpc_hierarchicalmpc_reference PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dmpc_hierarchicalmpc_reference
  PUBLIC dieselmpc::hierarchicalmpc dieselmpc::lpv Eigen3::Eigen
  PRIVATE PkgConfig::NLOPT dieselmpc::calibration dmpc_airpath_model)
target_compile_features(dmpc_hierarchicalmpc_reference PUBLIC cxx_std_20)
