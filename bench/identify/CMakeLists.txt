# Wall time of the whole identification (99 points through the FMUs), one thread against two.
add_executable(bench_identify bench_identify.cpp)
target_link_libraries(bench_identify PRIVATE dmpc_identify dieselmpc::test_paths benchmark::benchmark)
add_dependencies(bench_identify DieselAirpath_fmu EmissionsNN_fmu)
