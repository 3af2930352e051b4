# LPV identification (issue 6, docs/identify.md): excitation signals, one-step-ahead least squares, the
# per-point co-simulation of plant + emissions FMU through the master, the grid runner with a thread pool,
# the WHTC validation (calibration tables, cycle driver, plot) and the `identify` command (command.hpp).
# Tables are written with the LPV library of the controller (lib/lpv).
add_library(dmpc_identify_fit STATIC excitation.cpp least_squares.cpp stable_least_squares.cpp)
add_library(dieselmpc::identify_fit ALIAS dmpc_identify_fit)
target_include_directories(dmpc_identify_fit PUBLIC ${CMAKE_SOURCE_DIR}/master)
target_link_libraries(dmpc_identify_fit PUBLIC dieselmpc_hierarchicalmpc Eigen3::Eigen)
target_compile_features(dmpc_identify_fit PUBLIC cxx_std_20)
target_link_libraries(dmpc_identify_fit PUBLIC dieselmpc::signals)  # the contract's signal names

add_library(dmpc_identify STATIC plant_mapping.cpp point_run.cpp grid_identify.cpp baseline.cpp validation.cpp command.cpp)
add_library(dieselmpc::identify ALIAS dmpc_identify)
target_link_libraries(dmpc_identify PUBLIC dieselmpc::signals)  # the contract's signal names
target_link_libraries(dmpc_identify PUBLIC dieselmpc::identify_fit dmpc_master dieselmpc_hierarchicalmpc dieselmpc::calibration
                                    dieselmpc::cycles dmpc_plot dieselmpc::common Threads::Threads
                             PRIVATE dieselmpc::datadir)
target_compile_definitions(dmpc_identify PRIVATE DIESELMPC_VERSION="${PROJECT_VERSION}")
