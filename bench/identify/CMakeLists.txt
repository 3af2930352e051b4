# Wall time of the whole identification (99 points through the FMUs), one thread against two.
if(TARGET dmpc_identify AND TARGET benchmark::benchmark)
  add_executable(bench_identify bench_identify.cpp)
  target_link_libraries(bench_identify PRIVATE dmpc_identify benchmark::benchmark)
  target_compile_definitions(bench_identify PRIVATE
    IDENTIFY_BENCH_FMU_DIR="${CMAKE_BINARY_DIR}/fmus"
    IDENTIFY_BENCH_RESOURCES_DIR="${CMAKE_SOURCE_DIR}/resources")
  foreach(fmu DieselAirpath_fmu EmissionsNN_fmu)
    if(TARGET ${fmu})
      add_dependencies(bench_identify ${fmu})
    endif()
  endforeach()
endif()
