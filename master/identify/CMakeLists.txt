# LPV identification (issue 6, docs/identify.md): excitation signals, one-step-ahead least squares, the
# per-point co-simulation of plant + emissions FMU through the master, the grid runner with a thread pool,
# the WHTC validation and the `identify` subcommand. Tables are written with the LPV library of the
# controller (fmu/hierarchicalmpc/lpv).
add_library(dmpc_identify_fit STATIC excitation.cpp least_squares.cpp stable_least_squares.cpp)
target_include_directories(dmpc_identify_fit PUBLIC ${CMAKE_SOURCE_DIR}/master)
target_link_libraries(dmpc_identify_fit PUBLIC dieselmpc_hierarchicalmpc Eigen3::Eigen)
target_compile_features(dmpc_identify_fit PUBLIC cxx_std_20)

add_library(dmpc_identify STATIC plant_mapping.cpp point_run.cpp grid_identify.cpp baseline.cpp)
target_link_libraries(dmpc_identify PUBLIC dmpc_identify_fit dmpc_master dieselmpc_hierarchicalmpc Threads::Threads
                      PRIVATE dieselmpc::datadir)
target_compile_definitions(dmpc_identify PRIVATE DIESELMPC_VERSION="${PROJECT_VERSION}")
# The calibration's tables (grid, baseline positions, targets) when the library exists (master/calibrate
# sorts before this folder); otherwise only the documented provisional baseline is available.
if(TARGET dieselmpc::calibration)
  target_link_libraries(dmpc_identify PUBLIC dieselmpc::calibration)
  target_compile_definitions(dmpc_identify PUBLIC DMPC_IDENTIFY_HAVE_CALIBRATION=1)
  # The WHTC validation needs the calibration (curves, look-up tables), the cycle driver and the plot library.
  # master/plot sorts after this folder: test for its folder, the target is resolved at generation.
  if(TARGET dmpc_cycles AND EXISTS ${CMAKE_SOURCE_DIR}/master/plot/CMakeLists.txt)
    target_sources(dmpc_identify PRIVATE validation.cpp)
    target_link_libraries(dmpc_identify PUBLIC dmpc_cycles dmpc_plot)
    target_compile_definitions(dmpc_identify PUBLIC DMPC_IDENTIFY_HAVE_VALIDATION=1)
  endif()
endif()
# The subcommand entry, only for the `dieselmpc` executable (dmpc_cli's table names every subcommand).
add_library(dmpc_identify_cli STATIC identify_cli.cpp)
target_link_libraries(dmpc_identify_cli PUBLIC dmpc_identify dmpc_cli)
dieselmpc_add_cli_library(dmpc_identify_cli)
