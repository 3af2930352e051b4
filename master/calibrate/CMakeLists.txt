# The `calibrate` step (dmpc_calibrate: optimisations on the plant and emissions libraries or a plant FMU
# (fmi_plant, through master/import), NLopt, and the
# command, command.hpp); the tables it writes are the library lib/calibration (dieselmpc::calibration).
add_library(dmpc_calibrate STATIC src/engine_point.cpp src/fmi_plant.cpp src/calibration.cpp src/command.cpp)
add_library(dieselmpc::calibrate ALIAS dmpc_calibrate)
target_include_directories(dmpc_calibrate PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dmpc_calibrate PUBLIC dieselmpc::calibration dmpc_airpath_model dmpc_emissions_physics
                                      PkgConfig::NLOPT Threads::Threads dieselmpc::common dmpc_import PRIVATE dieselmpc::datadir)
target_compile_definitions(dmpc_calibrate PRIVATE DIESELMPC_VERSION="${PROJECT_VERSION}")
target_include_directories(dmpc_calibrate PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
