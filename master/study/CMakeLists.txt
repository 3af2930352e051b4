# The study's tables: the paper's Tables 2-5 (our % changes beside the paper's, with agreement), the
# per-run KPI/tracking table and the physics second opinion, as Markdown and CSV. docs/study.md.
add_library(dmpc_study STATIC paper_results.cpp tables.cpp)
target_include_directories(dmpc_study PUBLIC ${CMAKE_SOURCE_DIR}/master)
target_link_libraries(dmpc_study PUBLIC dmpc_kpi dmpc_csv)
target_compile_features(dmpc_study PUBLIC cxx_std_20)
