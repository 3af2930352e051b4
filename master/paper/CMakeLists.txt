# The paper study (`dieselmpc paper`): plan, parallel runs on the in-process master, tables, figures,
# summary. docs/study.md. Needs the calibration tables (master/calibrate) for the cycles.
if(NOT TARGET dmpc_cycles_cli)
  message(STATUS "master/paper: no dmpc_cycles_cli (master/calibrate): the paper subcommand is not built")
  return()
endif()
add_library(dmpc_paper STATIC plan.cpp run.cpp study_runner.cpp figures.cpp outputs.cpp)
target_include_directories(dmpc_paper PUBLIC ${CMAKE_SOURCE_DIR}/master)
target_link_libraries(dmpc_paper PUBLIC dmpc_master dmpc_study dmpc_cycles_cli dmpc_fmu_dir Threads::Threads)
target_compile_features(dmpc_paper PUBLIC cxx_std_20)

add_library(dmpc_paper_cli STATIC paper_main.cpp)
target_link_libraries(dmpc_paper_cli PUBLIC dmpc_paper PRIVATE dieselmpc::datadir)
if(COMMAND dieselmpc_add_cli_library)
  dieselmpc_add_cli_library(dmpc_paper_cli)
endif()
