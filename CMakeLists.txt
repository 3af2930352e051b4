cmake_minimum_required(VERSION 3.25)
project(dieselmpc VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_C_STANDARD 11)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
# Portable x86-64 code everywhere by default: FMU binaries must run on any x86-64.
# Code that wants AVX2/FMA (NN training, inference kernels) opts in per target or by runtime dispatch.
add_compile_options(-Wall -Wextra -Wno-unused-parameter)

# Sanitizers for every target, e.g. "address,undefined" (scripts/sanitize.sh); libFuzzer targets in
# fuzz/ with clang (scripts/fuzz.sh). Both off in the normal build.
set(DIESELMPC_SANITIZE "" CACHE STRING "-fsanitize= list for every target (empty: none)")
option(DIESELMPC_FUZZ "Build the libFuzzer targets in fuzz/ (clang)" OFF)
if(DIESELMPC_SANITIZE)
  add_compile_options(-fsanitize=${DIESELMPC_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${DIESELMPC_SANITIZE})
endif()
if(DIESELMPC_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

option(DIESELMPC_BUILD_TESTS "Build the GoogleTest suites" ON)
option(DIESELMPC_BUILD_BENCH "Build the Google Benchmark programs" ON)

# Where the shared reference material lives (schemas, model docs, cycles); tests skip what is absent.
set(DIESELMPC_SHARED_DIR "${CMAKE_CURRENT_SOURCE_DIR}/../shared" CACHE PATH "The project's shared/ folder")

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(DieselmpcDependencies)
include(DieselmpcSubdirs)
include(DieselmpcFmu)          # dieselmpc_add_fmu(): unit -> <build>/fmus/<Name>.fmu

if(DIESELMPC_BUILD_TESTS)
  enable_testing()
  include(GoogleTest)
endif()

add_subdirectory(lib)               # shared formats (layer 0): lib/<name>/include/dieselmpc/<name>/
add_subdirectory(fmu)               # FMI 2.0 C API, the one adapter, one folder per unit
add_subdirectory(modelDescription)  # modelDescription.xml generator (build time)
add_subdirectory(master)            # importer, system, algorithm, observers, CLI
if(DIESELMPC_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(DIESELMPC_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(DIESELMPC_FUZZ)
  add_subdirectory(fuzz)
endif()
