# Tuning sweeps (`dieselmpc sweep`, command.hpp): spec, manifest and result files, the in-process and SLURM
# engines, collect with the Pareto front. Runs go through the paper step's run path (master/paper). docs/sweep.md.
add_library(dmpc_sweep STATIC src/hash.cpp src/spec.cpp src/sweep.cpp src/results.cpp src/engine.cpp src/slurm.cpp src/pareto.cpp src/collect.cpp src/command.cpp)
add_library(dieselmpc::sweep ALIAS dmpc_sweep)
target_include_directories(dmpc_sweep PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dmpc_sweep PUBLIC dieselmpc::paper dieselmpc::kpi dmpc_plot dieselmpc::common Threads::Threads PRIVATE dieselmpc::datadir)
target_compile_features(dmpc_sweep PUBLIC cxx_std_20)
target_link_libraries(dmpc_sweep PUBLIC dieselmpc::signals)  # the contract's signal names
target_include_directories(dmpc_sweep PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
