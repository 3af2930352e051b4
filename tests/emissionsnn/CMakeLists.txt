# EmissionsNN: weights file, dispatched kernels, inference, and the training procedure.
add_executable(test_emissionsnn
  test_weights_file.cpp
  test_dense_kernels.cpp
  test_mlp_inference.cpp)
target_link_libraries(test_emissionsnn PRIVATE dmpc_nn GTest::gtest_main)
gtest_discover_tests(test_emissionsnn TEST_PREFIX "emissionsnn." DISCOVERY_TIMEOUT 60)

add_executable(test_emissionsnn_train
  test_rng.cpp
  test_mlp_trainer.cpp
  test_gemm.cpp
  test_data_prep.cpp
  test_train_pipeline.cpp
  test_coverage.cpp
  test_analyser_lag.cpp
  test_static_floor.cpp
  test_input_memory.cpp
  test_shipped_model.cpp)
target_link_libraries(test_emissionsnn_train PRIVATE dmpc_train dmpc_cli dmpc_dyno dieselmpc::test_support GTest::gtest_main)
target_link_libraries(test_emissionsnn_train PRIVATE dieselmpc::test_paths)
gtest_discover_tests(test_emissionsnn_train TEST_PREFIX "emissionsnn.train." DISCOVERY_TIMEOUT 60)

# Optional cross-check against PyTorch itself (same initial weights, batches and hyper-parameters
# replayed with torch.optim.SGD + StepLR + nn.MSELoss). Skipped (exit 77) when torch is not
# importable: the project never needs PyTorch to build or test.
add_executable(emissionsnn_crosscheck_dump crosscheck_dump.cpp)
target_link_libraries(emissionsnn_crosscheck_dump PRIVATE dmpc_train)
find_program(DIESELMPC_SYSTEM_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(DIESELMPC_SYSTEM_PYTHON3)
  add_test(NAME emissionsnn.train.PyTorchCrossCheck
           COMMAND ${DIESELMPC_SYSTEM_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/crosscheck_pytorch.py
                   $<TARGET_FILE:emissionsnn_crosscheck_dump> ${CMAKE_CURRENT_BINARY_DIR}/crosscheck)
  set_tests_properties(emissionsnn.train.PyTorchCrossCheck PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120)
endif()

# The inference library goes into FMU binaries: no AVX outside the run-time dispatched kernels (AVX2, AVX-512).
add_test(NAME emissionsnn.PortableObjectCode
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_portable_isa.sh $<TARGET_FILE:dmpc_nn> "dense_avx2_fma|dense_avx512")
set_tests_properties(emissionsnn.PortableObjectCode PROPERTIES SKIP_RETURN_CODE 77)
# The trainer (and so the CLI that links it): AVX only in the dispatched GEMM builds (their renamed Eigen).
add_test(NAME emissionsnn.TrainerPortableObjectCode
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_portable_isa.sh $<TARGET_FILE:dmpc_train> "dieselmpc_eigen_avx2|8avx2_fma|dieselmpc_eigen_avx512|6avx512")
set_tests_properties(emissionsnn.TrainerPortableObjectCode PROPERTIES SKIP_RETURN_CODE 77)
# The whole CLI: AVX only in the dispatched trainer GEMMs, the inference library's dispatched kernel and the
# QP solver's AVX2 clones of its Cholesky kernels (target_clones, chosen at load time).
add_test(NAME emissionsnn.CliPortableObjectCode
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_portable_isa.sh $<TARGET_FILE:dieselmpc>
                 "dieselmpc_eigen_avx2|8avx2_fma|dieselmpc_eigen_avx512|6avx512|dense_avx2_fma|dense_avx512|cholesky_[a-z_]*in_place.*avx2")
set_tests_properties(emissionsnn.CliPortableObjectCode PROPERTIES SKIP_RETURN_CODE 77)

# The EmissionsNN FMU through its C API (dlopen). Links dmpc_train for the trainer's forward pass.
add_executable(test_emissionsnn_fmu test_fmu.cpp)
target_link_libraries(test_emissionsnn_fmu PRIVATE dmpc_train dieselmpc::test_support GTest::gtest_main
                      Threads::Threads ${CMAKE_DL_LIBS})
target_link_libraries(test_emissionsnn_fmu PRIVATE dieselmpc::test_paths)
add_dependencies(test_emissionsnn_fmu EmissionsNN_fmu)
add_dependencies(test_emissionsnn_fmu DieselAirpath_fmu)
gtest_discover_tests(test_emissionsnn_fmu TEST_PREFIX "emissionsnn." DISCOVERY_TIMEOUT 60)
# The finished FMU binary: AVX only inside the dispatched kernel.
add_test(NAME emissionsnn.FmuPortableObjectCode
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_portable_isa.sh $<TARGET_FILE:fmu_EmissionsNN> "dense_avx2_fma|dense_avx512")
set_tests_properties(emissionsnn.FmuPortableObjectCode PROPERTIES SKIP_RETURN_CODE 77)
