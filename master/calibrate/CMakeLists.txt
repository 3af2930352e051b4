# The `calibrate` step (dmpc_calibrate: optimisations on the plant and emissions libraries, NLopt); the
# tables it writes are the library lib/calibration (dieselmpc::calibration).
add_library(dmpc_calibrate STATIC engine_point.cpp calibration.cpp calibrate_main.cpp cli_entry.cpp)
target_include_directories(dmpc_calibrate PUBLIC ${CMAKE_SOURCE_DIR}/master)
target_link_libraries(dmpc_calibrate PUBLIC dieselmpc::calibration dmpc_airpath_model dmpc_emissions_physics
                                      PkgConfig::NLOPT Threads::Threads PRIVATE dieselmpc::datadir)
target_compile_definitions(dmpc_calibrate PRIVATE DIESELMPC_VERSION="${PROJECT_VERSION}")

# The CLI folder (master/cli) is added after this one (name order), so link into its executable once
# the top-level directory has been processed.
cmake_language(DEFER DIRECTORY ${CMAKE_SOURCE_DIR} CALL target_link_libraries dieselmpc PRIVATE dmpc_calibrate)
