# Third-party dependencies, all from Debian packages (scripts/setup.sh installs them).
find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBXML2 REQUIRED IMPORTED_TARGET libxml-2.0)
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET libzip)
pkg_check_modules(NLOPT REQUIRED IMPORTED_TARGET nlopt)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)   # master/plot: the figures

# SUNDIALS: linked statically into the plant FMU, so its .so needs nothing beyond the C runtime.
find_library(SUNDIALS_CVODE_STATIC NAMES libsundials_cvode.a REQUIRED)
find_library(SUNDIALS_NVECSERIAL_STATIC NAMES libsundials_nvecserial.a REQUIRED)
find_library(SUNDIALS_SUNMATDENSE_STATIC NAMES libsundials_sunmatrixdense.a REQUIRED)
find_library(SUNDIALS_SUNLINSOLDENSE_STATIC NAMES libsundials_sunlinsoldense.a REQUIRED)
find_path(SUNDIALS_INCLUDE_DIR cvode/cvode.h REQUIRED)
add_library(dieselmpc_sundials INTERFACE)
target_include_directories(dieselmpc_sundials SYSTEM INTERFACE ${SUNDIALS_INCLUDE_DIR})
target_link_libraries(dieselmpc_sundials INTERFACE
  ${SUNDIALS_CVODE_STATIC} ${SUNDIALS_SUNLINSOLDENSE_STATIC} ${SUNDIALS_SUNMATDENSE_STATIC}
  ${SUNDIALS_NVECSERIAL_STATIC} m)

if(DIESELMPC_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
if(DIESELMPC_BUILD_BENCH)
  find_package(benchmark REQUIRED)
endif()
