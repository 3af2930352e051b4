# CSV tables: reading with named columns and units, writing (docs/cycles.md, docs/calibration.md).
add_library(dmpc_csv STATIC src/csv_table.cpp)
add_library(dieselmpc::csv ALIAS dmpc_csv)
target_include_directories(dmpc_csv PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dmpc_csv PUBLIC dmpc_text)
target_compile_features(dmpc_csv PUBLIC cxx_std_20)
set_target_properties(dmpc_csv PROPERTIES POSITION_INDEPENDENT_CODE ON)
