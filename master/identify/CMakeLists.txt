# LPV identification (issue 6, docs/identify.md): excitation signals, one-step-ahead least squares, the
# per-point co-simulation of plant + emissions FMU through the master, the grid runner with a thread pool,
# the WHTC validation (calibration tables, cycle driver, plot) and the `identify` command (command.hpp).
# Tables are written with the LPV library of the controller (lib/lpv).
add_library(dmpc_identify_fit STATIC src/excitation.cpp src/least_squares.cpp src/stable_least_squares.cpp)
add_library(dieselmpc::identify_fit ALIAS dmpc_identify_fit)
target_include_directories(dmpc_identify_fit PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dmpc_identify_fit PUBLIC dieselmpc_hierarchicalmpc Eigen3::Eigen)
target_compile_features(dmpc_identify_fit PUBLIC cxx_std_20)
target_link_libraries(dmpc_identify_fit PUBLIC dieselmpc::signals)  # the contract's signal names

add_library(dmpc_identify STATIC src/plant_mapping.cpp src/point_run.cpp src/grid_identify.cpp src/baseline.cpp src/validation.cpp src/command.cpp)
add_library(dieselmpc::identify ALIAS dmpc_identify)
target_link_libraries(dmpc_identify PUBLIC dieselmpc::signals)  # the contract's signal names
target_link_libraries(dmpc_identify PUBLIC dieselmpc::identify_fit dmpc_master dieselmpc_hierarchicalmpc dieselmpc::calibration
                                    dieselmpc::cycles dmpc_plot dieselmpc::common Threads::Threads
                             PRIVATE dieselmpc::datadir)
target_compile_definitions(dmpc_identify PRIVATE DIESELMPC_VERSION="${PROJECT_VERSION}")
target_include_directories(dmpc_identify_fit PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_include_directories(dmpc_identify PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
