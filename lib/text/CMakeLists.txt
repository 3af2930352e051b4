# Number formatting (the one way numbers become text in messages and files) and bounded file reading.
add_library(dmpc_text STATIC src/number.cpp)
add_library(dieselmpc::text ALIAS dmpc_text)
target_include_directories(dmpc_text PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(dmpc_text PUBLIC cxx_std_20)
set_target_properties(dmpc_text PROPERTIES POSITION_INDEPENDENT_CODE ON)
