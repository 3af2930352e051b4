#!/usr/bin/env bash
# AddressSanitizer + UndefinedBehaviorSanitizer build of dieselmpc and its tests, then the tests.
# GCC with the sanitizers' shared runtimes, so that the FMU libraries a test or the master dlopens
# are instrumented and report into the same runtime. Leak checking is on (LeakSanitizer).
# Usage:
#   scripts/sanitize.sh          everything in build-asan/ (DIESELMPC_ASAN_BUILD_DIR), the whole suite
#   scripts/sanitize.sh --fast   the subset CI runs: the master library (import, isolation, hostile
#                                inputs, system, execution) and the CSV reader, with the fixture FMUs
#                                and EmissionsPhysics.fmu
#   further arguments go to ctest (e.g. -R master.Hostile)
# Suppressions: scripts/sanitizers/*.supp, each entry justified there (third-party code only).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build_dir="${DIESELMPC_ASAN_BUILD_DIR:-$here/build-asan}"
fast=0
if [[ "${1:-}" == "--fast" ]]; then fast=1; shift; fi

"$here/scripts/setup.sh" --packages-only

cmake -S "$here" -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g" -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" \
  -DDIESELMPC_SANITIZE=address,undefined -DDIESELMPC_BUILD_BENCH=OFF
if ((fast)); then
  # Not the `dieselmpc` binary (it links every pipeline step) nor fmi_layer_tests (it needs every FMU):
  # the CLI and FMI-layer tests run in the full mode. EmissionsPhysics.fmu: the pool-leak test's FMU.
  cmake --build "$build_dir" --parallel "$(nproc)" --target \
    test_master test_master_csv dmpc_fixture_fmus EmissionsPhysics_fmu
  tests=(-R '^master\.(Master|Hostile)' -E '^master\.MasterCli\.')
else
  cmake --build "$build_dir" --parallel "$(nproc)"
  tests=()
fi

export ASAN_OPTIONS="detect_leaks=1:halt_on_error=1:strict_string_checks=1:check_initialization_order=1:detect_stack_use_after_return=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:suppressions=$here/scripts/sanitizers/ubsan.supp"
export LSAN_OPTIONS="suppressions=$here/scripts/sanitizers/lsan.supp:print_suppressions=0"
cd "$build_dir"
ctest --output-on-failure --parallel "$(nproc)" --timeout 3000 "${tests[@]}" "$@"
