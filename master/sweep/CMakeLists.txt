# Tuning sweeps (`dieselmpc sweep`): spec, manifest and result files, the in-process and SLURM engines,
# collect with the Pareto front. Runs go through the paper step's run path (master/paper). docs/sweep.md.
if(NOT TARGET dmpc_paper)
  message(STATUS "master/sweep: no dmpc_paper (master/paper): the sweep subcommand is not built")
  return()
endif()
add_library(dmpc_sweep STATIC hash.cpp spec.cpp sweep.cpp results.cpp engine.cpp slurm.cpp pareto.cpp collect.cpp)
target_include_directories(dmpc_sweep PUBLIC ${CMAKE_SOURCE_DIR}/master)
target_link_libraries(dmpc_sweep PUBLIC dmpc_paper dmpc_study dieselmpc::kpi dmpc_plot Threads::Threads)
target_compile_features(dmpc_sweep PUBLIC cxx_std_20)

add_library(dmpc_sweep_cli STATIC sweep_main.cpp)
target_link_libraries(dmpc_sweep_cli PUBLIC dmpc_sweep PRIVATE dieselmpc::datadir)
if(COMMAND dieselmpc_add_cli_library)
  dieselmpc_add_cli_library(dmpc_sweep_cli)
endif()
