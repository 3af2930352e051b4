# Observers: CSV recorder, progress, run summary. dmpc_master is the whole in-process library.
add_library(dmpc_observers STATIC src/csv_recorder.cpp src/series_recorder.cpp src/progress.cpp src/kpi.cpp)
# `simulate --kpi` computes with the study's KPI library (master/kpi).
target_link_libraries(dmpc_observers PUBLIC dieselmpc::kpi)
target_include_directories(dmpc_observers PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dmpc_observers PUBLIC dmpc_algorithm dieselmpc::csv)

# The master library for other pipeline steps: import + system + algorithm + observers.
add_library(dmpc_master INTERFACE)
target_link_libraries(dmpc_master INTERFACE dmpc_observers dmpc_algorithm dmpc_system dmpc_import dieselmpc::csv)
target_include_directories(dmpc_observers PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
