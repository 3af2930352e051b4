# `dieselmpc dyno`: the virtual test cell (docs/dyno.md). The baseline calibration and full-load curve come
# from `dieselmpc calibrate`'s tables.
add_library(dmpc_dyno STATIC src/envelope.cpp src/design.cpp src/sensors.cpp src/test_cell.cpp src/procedures.cpp src/dataset.cpp src/command.cpp)
add_library(dieselmpc::dyno ALIAS dmpc_dyno)
target_include_directories(dmpc_dyno PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dmpc_dyno PUBLIC dmpc_master dmpc_emissions_physics Threads::Threads dieselmpc::common
                                PRIVATE dieselmpc::calibration dieselmpc::cycles dieselmpc::datadir)
target_compile_features(dmpc_dyno PUBLIC cxx_std_20)
target_link_libraries(dmpc_dyno PUBLIC dieselmpc::signals)  # the contract's signal names
target_compile_definitions(dmpc_dyno PRIVATE DIESELMPC_VERSION="${PROJECT_VERSION}")
target_include_directories(dmpc_dyno PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
