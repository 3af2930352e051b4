# The system: SSP 1.0 (.ssd/.ssv) subset, resolved against the FMUs, with the Gauss–Seidel order.
add_library(dmpc_system STATIC src/ssp.cpp src/system.cpp src/fmu_dir.cpp)
target_include_directories(dmpc_system PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dmpc_system PUBLIC dmpc_import PRIVATE PkgConfig::LIBXML2)

# Build tool: packs a system file and the FMUs into the folder of a self-contained SSP archive.
add_executable(dmpc_ssp_pack src/ssp_pack_main.cpp)
target_link_libraries(dmpc_ssp_pack PRIVATE dmpc_system)

# <build>/closed_loop.ssp: resources/systems/closed_loop.ssd with its FMUs, tuning and start values in one
# SSP 1.0 archive (SystemStructure.ssd at the root), for third-party SSP tools and `dieselmpc simulate` /
# `paper --system` alike (docs/importing.md).
set(_ssp_stage "${CMAKE_BINARY_DIR}/ssp/closed_loop")
set(_ssp "${CMAKE_BINARY_DIR}/closed_loop.ssp")
set(_ssp_fmus "")
foreach(_unit DieselAirpath EmissionsNN EmissionsPhysics HierarchicalMPC)
  list(APPEND _ssp_fmus "${CMAKE_BINARY_DIR}/fmus/${_unit}.fmu" ${_unit}_fmu)
endforeach()
add_custom_command(OUTPUT "${_ssp}"
  COMMAND dmpc_ssp_pack "${PROJECT_SOURCE_DIR}/resources/systems/closed_loop.ssd" "${CMAKE_BINARY_DIR}/fmus" "${_ssp_stage}"
  COMMAND ${CMAKE_COMMAND} -E rm -f "${_ssp}"
  COMMAND ${CMAKE_COMMAND} -E chdir "${_ssp_stage}" ${CMAKE_COMMAND} -E tar cf "${_ssp}" --format=zip --
          SystemStructure.ssd resources
  DEPENDS dmpc_ssp_pack "${PROJECT_SOURCE_DIR}/resources/systems/closed_loop.ssd"
          "${PROJECT_SOURCE_DIR}/resources/hierarchicalmpc/baseline.ssv" ${_ssp_fmus}
  COMMENT "SSP archive ${_ssp}" VERBATIM)
add_custom_target(closed_loop_ssp ALL DEPENDS "${_ssp}")
target_include_directories(dmpc_system PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_include_directories(dmpc_ssp_pack PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
