# The paper study (`dieselmpc paper`, command.hpp): plan, parallel runs on the in-process master, tables,
# figures, summary. docs/study.md. The cycles come from the calibration tables (master/cycles).
# paper_results, tables, result_figures (namespace dieselmpc::study): the paper's Tables 2-5 with our %
# changes beside the paper's, the per-run and physics tables (Markdown, CSV), and the figure descriptions
# (Figs 3-10) from recorded results; targets (issue 12 item 5's targets judged on the runs' KPIs); also what `sweep collect` uses.
# fmu_resources: the resource files the study's FMUs carry against the source tree's (report.md, "FMU resources").
add_library(dmpc_paper STATIC src/paper_results.cpp src/tables.cpp src/targets.cpp src/result_figures.cpp
                              src/fmu_resources.cpp src/plan.cpp src/run.cpp src/study_runner.cpp src/figures.cpp src/outputs.cpp src/command.cpp)
add_library(dieselmpc::paper ALIAS dmpc_paper)
target_include_directories(dmpc_paper PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dmpc_paper PUBLIC dmpc_master dieselmpc::kpi dieselmpc::csv dmpc_plot dieselmpc::cycles dieselmpc::common Threads::Threads
                          PRIVATE dieselmpc::datadir)
target_compile_features(dmpc_paper PUBLIC cxx_std_20)
target_link_libraries(dmpc_paper PUBLIC dieselmpc::signals)  # the contract's signal names
target_include_directories(dmpc_paper PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
