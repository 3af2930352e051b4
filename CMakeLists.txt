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
include(DieselmpcWarnings)     # dieselmpc::warnings (+ -Werror with DIESELMPC_WERROR)
link_libraries(dieselmpc::warnings)  # every target created below uses it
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
include(DieselmpcTestPaths)        # dieselmpc::test_paths: the generated header of paths, for tests/ and bench/
if(DIESELMPC_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(DIESELMPC_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(DIESELMPC_FUZZ)
  add_subdirectory(fuzz)
endif()

# The data folder of the build tree, <build>/share/dieselmpc/, which lib/datadir finds from the
# executables (docs/CONTRIBUTING.md "Data at run time"): links, so edits in the checkout count at once.
set(dieselmpc_share "${PROJECT_BINARY_DIR}/share/dieselmpc")
file(MAKE_DIRECTORY "${dieselmpc_share}")
foreach(link IN ITEMS "resources|${PROJECT_SOURCE_DIR}/resources" "cycles|${PROJECT_SOURCE_DIR}/cycles"
                      "fmus|${PROJECT_BINARY_DIR}/fmus")
  string(REPLACE "|" ";" link "${link}")
  list(GET link 0 name)
  list(GET link 1 target)
  file(CREATE_LINK "${target}" "${dieselmpc_share}/${name}" SYMBOLIC)
endforeach()

# cmake --install <build> --prefix <p>: <p>/bin/dieselmpc and its data in <p>/share/dieselmpc/.
include(GNUInstallDirs)
install(TARGETS dieselmpc RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY resources cycles DESTINATION ${CMAKE_INSTALL_DATADIR}/dieselmpc)
get_property(dieselmpc_fmus GLOBAL PROPERTY DIESELMPC_FMUS)
foreach(entry IN LISTS dieselmpc_fmus)
  string(REPLACE "|" ";" fields "${entry}")
  list(GET fields 2 archive)
  if(archive MATCHES "^${PROJECT_BINARY_DIR}/fmus/")  # the products, not the test fixtures
    install(FILES "${archive}" DESTINATION ${CMAKE_INSTALL_DATADIR}/dieselmpc/fmus)
  endif()
endforeach()
