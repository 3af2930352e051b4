# The study's tables (the paper's Tables 2-5 with our % changes beside the paper's and agreement, the
# per-run KPI/tracking table, the physics second opinion; Markdown and CSV) and its figure
# descriptions (Figs 3-10 from recorded results). docs/study.md.
add_library(dmpc_study STATIC paper_results.cpp tables.cpp figures.cpp)
target_include_directories(dmpc_study PUBLIC ${CMAKE_SOURCE_DIR}/master)
target_link_libraries(dmpc_study PUBLIC dieselmpc::kpi dieselmpc::csv dmpc_plot)
target_compile_features(dmpc_study PUBLIC cxx_std_20)
