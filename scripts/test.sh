#!/usr/bin/env bash
# The project's test command: set up (installing missing packages), build, run every test.
# Then (CI too) the sanitizer subset (scripts/sanitize.sh --fast, ASan + UBSan) and a short fuzzing
# smoke run (scripts/fuzz.sh --smoke); DIESELMPC_SKIP_SANITIZERS=1 skips both for a quick local run.
# Usage: scripts/test.sh [extra ctest arguments]
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build_dir="${DIESELMPC_BUILD_DIR:-$here/build}"
# CI builds with -Werror (cmake/DieselmpcWarnings.cmake); setup.sh passes it on to the configure step.
if [[ "${CI:-}" == true ]]; then export DIESELMPC_WERROR=ON; fi
"$here/scripts/setup.sh" "$build_dir"
cd "$build_dir"
ctest --output-on-failure --parallel "$(nproc)" --timeout 1500 "$@"
if [[ "${DIESELMPC_SKIP_SANITIZERS:-0}" != 1 ]]; then
  "$here/scripts/sanitize.sh" --fast
  "$here/scripts/fuzz.sh" --smoke
fi
