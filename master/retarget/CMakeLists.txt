# The `retarget` step (dmpc_retarget, retarget.hpp): calibrate, dyno, train, identify on another plant FMU, then
# the tunings, the step/ramp case and the closed loop for it, all into one folder (docs/retarget.md).
add_library(dmpc_retarget STATIC src/retarget.cpp src/tunings.cpp)
add_library(dieselmpc::retarget ALIAS dmpc_retarget)
target_include_directories(dmpc_retarget PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dmpc_retarget PUBLIC dieselmpc::calibrate dieselmpc::dyno dieselmpc::train dieselmpc::identify
                                           dieselmpc::cycles dieselmpc::common dmpc_import dieselmpc::hierarchicalmpc
                                    PRIVATE dieselmpc::datadir dieselmpc::lpv dieselmpc::csv dieselmpc::signals)
target_include_directories(dmpc_retarget PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
