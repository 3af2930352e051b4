# `dieselmpc dyno`: the virtual test cell (docs/dyno.md). Library dmpc_dyno; the CLI links it.
add_library(dmpc_dyno STATIC envelope.cpp design.cpp sensors.cpp test_cell.cpp procedures.cpp dataset.cpp dyno_main.cpp)
target_include_directories(dmpc_dyno PUBLIC ${CMAKE_SOURCE_DIR}/master)
target_link_libraries(dmpc_dyno PUBLIC dmpc_master dmpc_emissions_physics Threads::Threads PRIVATE dmpc_cli dieselmpc::datadir)
target_compile_features(dmpc_dyno PUBLIC cxx_std_20)
target_compile_definitions(dmpc_dyno PRIVATE DIESELMPC_VERSION="${PROJECT_VERSION}")
# The baseline calibration and full-load curve come from `dieselmpc calibrate`'s tables when its reader
# library exists in this build (master/calibrate is configured before this folder).
if(TARGET dieselmpc::calibration)
  target_link_libraries(dmpc_dyno PRIVATE dieselmpc::calibration)
  target_compile_definitions(dmpc_dyno PRIVATE DIESELMPC_DYNO_HAVE_CALIBRATION)
endif()

dieselmpc_add_cli_library(dmpc_dyno)
