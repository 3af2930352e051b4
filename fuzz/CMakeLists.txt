# libFuzzer targets (clang only; configure with -DDIESELMPC_FUZZ=ON, see scripts/fuzz.sh): one per reader
# of files that come from elsewhere. The whole build is instrumented (fuzzer-no-link + the sanitizers
# of DIESELMPC_SANITIZE); only these targets and the libraries they need are built by the script.
function(dmpc_fuzz_target name)
  add_executable(${name} ${name}.cpp ${ARGN})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endfunction()

dmpc_fuzz_target(fuzz_model_description)
target_link_libraries(fuzz_model_description PRIVATE dieselmpc_md_xml)

dmpc_fuzz_target(fuzz_csv)
target_link_libraries(fuzz_csv PRIVATE dieselmpc::csv)

dmpc_fuzz_target(fuzz_elf ${PROJECT_SOURCE_DIR}/master/check/src/elf_reader.cpp)
target_include_directories(fuzz_elf PRIVATE ${PROJECT_SOURCE_DIR}/master/check/include ${PROJECT_SOURCE_DIR}/master/import/include)

dmpc_fuzz_target(fuzz_ssp)
target_link_libraries(fuzz_ssp PRIVATE dmpc_system)

dmpc_fuzz_target(fuzz_weights)
target_link_libraries(fuzz_weights PRIVATE dmpc_nn)

# The LPV reader and table only (lib/lpv), not the controller library.
dmpc_fuzz_target(fuzz_lpv)
target_link_libraries(fuzz_lpv PRIVATE dieselmpc::lpv)

dmpc_fuzz_target(fuzz_calibration)
target_link_libraries(fuzz_calibration PRIVATE dieselmpc::calibration)
