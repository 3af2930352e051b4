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
  test_data_prep.cpp
  test_train_pipeline.cpp)
target_link_libraries(test_emissionsnn_train PRIVATE dmpc_train GTest::gtest_main)
gtest_discover_tests(test_emissionsnn_train TEST_PREFIX "emissionsnn.train." DISCOVERY_TIMEOUT 60)
